"""The ``tin-refine`` command line.

Subcommands are verbs (``build``, ``batch``, ``grid``, ``contours``, ``tan``, ``info``,
``triangulate``). Data and ``--json``
summaries go to stdout, logs to stderr. Exit codes: 0 ok, 1 failure, 2 usage, 130 SIGINT,
143 SIGTERM. Every output follows :mod:`tin_refine.io.atomic`: checked before the work,
locked against other runs, written to a temporary file beside the target, read back, and
renamed into place only when every output of the command is written, so a failed or
interrupted command leaves none of its outputs. An existing output is replaced only with
``--overwrite``, and an input is never overwritten.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from ..errors import TinRefineError
from . import batch, build, contours, grid, info, signals, tan, triangulate
from .common import (
    IO_MODULES,
    CliError,
    Log,
    library_warnings,
    missing_module_message,
    one_line,
    say_library_warnings,
    summary_json,
    write_report,
)

__all__ = ["CliError", "main"]


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(
        prog="tin-refine",
        description="Conforming Delaunay TINs of underwater terrain (ETCM, exact predicates).",
    )
    sub = top.add_subparsers(dest="command", required=True)
    for module in (build, batch, grid, contours, tan, info, triangulate):
        module.add_parser(sub)
    return top


def main(argv: Sequence[str] | None = None) -> int:
    from ..io.atomic import output_run

    args = parser().parse_args(argv)
    verbose = bool(getattr(args, "verbose", False))
    with signals.handled(), library_warnings() as recorded:
        try:
            with output_run(quiet_native=not verbose) as run:
                summary = args.run(args)
                if isinstance(summary, dict) and len(recorded):
                    summary["library_warnings"] = recorded.lines()
                if summary is not None:
                    write_report(args, summary)
                run.commit()
        except SystemExit:
            raise
        except BaseException as exc:  # noqa: BLE001 - every failure is one line and a code
            if verbose:
                say_library_warnings(recorded, True, args.quiet)
            return _failed(exc, verbose)
    say_library_warnings(recorded, verbose, args.quiet, isinstance(summary, dict))
    if summary is None:  # the command printed its own output (info)
        return 0
    if getattr(args, "json", False):
        print(summary_json(summary))
    Log(args.quiet).info(args.done(args, summary))
    return int(summary.get("exit_code", 0)) if isinstance(summary, dict) else 0


_exit_silenced = False


def _silence_native_exit() -> None:
    """After a failed write, native libraries may still print at process exit (HDF5 says
    "infinite loop closing library" for the objects GDAL's BAG driver left open when its
    write failed): the failure is said in one line, so fd 2 goes to /dev/null once
    Python's own exit handlers run (before the C library's, where HDF5 closes)."""
    import atexit

    global _exit_silenced
    if _exit_silenced:
        return
    _exit_silenced = True

    def silence() -> None:
        try:
            sys.stderr.flush()
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, 2)
        except OSError:
            pass

    atexit.register(silence)


def _failed(exc: BaseException, verbose: bool) -> int:
    """Prints the one line for ``exc`` (re-raises it with ``-v``); the exit code."""
    signum = signals.signal_of(exc)
    if signum is not None:
        what = "interrupted" if signum.name == "SIGINT" else "terminated"
        print(f"tin-refine: {what} ({signum.name}); temporary files removed", file=sys.stderr)
        return signals.EXIT_CODES[signum]
    if verbose:
        raise exc
    _silence_native_exit()
    if isinstance(exc, ImportError) and (exc.name or "").split(".")[0] in IO_MODULES:
        message = missing_module_message(exc.name.split(".")[0])
        print(f"tin-refine: error: {message}", file=sys.stderr)
    elif isinstance(exc, (CliError, TinRefineError, ValueError, OSError)):
        print(f"tin-refine: error: {one_line(str(exc))}", file=sys.stderr)
    else:
        text = one_line(f"{type(exc).__name__}: {exc}")
        print(f"tin-refine: internal error: {text}", file=sys.stderr)
    return 1
