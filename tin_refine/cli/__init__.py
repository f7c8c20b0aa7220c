"""The ``tin-refine`` command line.

Subcommands are verbs (``build``, ``batch``, ``grid``, ``contours``, ``tan``, ``info``,
``triangulate``). Data and ``--json`` summaries go to stdout, logs to stderr. Exit codes:
0 ok, 1 failure, 2 usage. Outputs are written to a temporary file beside the target and
renamed into place; an existing output is replaced only with ``--overwrite``, and an
input is never overwritten.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ..errors import TinRefineError
from . import batch, build, contours, grid, info, tan, triangulate
from .common import CliError, Log, emit_summary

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
    args = parser().parse_args(argv)
    try:
        summary = args.run(args)
    except (CliError, TinRefineError, ValueError, OSError) as exc:
        if args.verbose:
            raise
        print(f"tin-refine: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("tin-refine: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if args.verbose:
            raise
        print(f"tin-refine: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    if summary is None:  # the command printed its own output (info)
        return 0
    emit_summary(args, summary)
    Log(args.quiet).info(args.done(args, summary))
    return int(summary.get("exit_code", 0)) if isinstance(summary, dict) else 0
