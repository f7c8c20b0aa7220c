"""What every subcommand shares: the one-line error, logging, progress, JSON output, and
the check of every output before the work starts."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import sys
import time
import warnings
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

#: How to get the optional modules the I/O needs (``pyproject.toml``'s ``io`` extra).
IO_EXTRA = 'pip install "tin-refine[io]"'
#: Modules of the ``io`` extra, by the name they are imported as.
IO_MODULES = ("pyogrio", "pyarrow", "shapely", "pyproj", "matplotlib", "rasterio", "h5py")


class CliError(Exception):
    """A failure to report as one line (exit code 1)."""


def add_output_flags(parser: argparse.ArgumentParser) -> None:
    """Flags of every subcommand that writes something and reports on it."""
    parser.add_argument("--report", type=Path, help="write the JSON summary to this file")
    parser.add_argument("--json", action="store_true", help="print the JSON summary to stdout")
    parser.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    add_log_flags(parser)


def add_log_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-q", "--quiet", action="store_true", help="no log lines on stderr")
    parser.add_argument("-v", "--verbose", action="store_true", help="tracebacks on error")


class Log:
    """Log lines and stage progress on stderr (silent with ``--quiet``).

    A stage is drawn as a bar of the stages done so far: redrawn in place on a terminal
    while it runs, and one line per finished stage (so logs stay readable in CI).
    """

    def __init__(self, quiet: bool = False, stages: tuple[str, ...] = ()) -> None:
        self.quiet = quiet
        self.stages = stages
        self._started: dict[str, float] = {}
        self._tty = sys.stderr.isatty()

    def info(self, message: str) -> None:
        if not self.quiet:
            print(f"tin-refine: {message}", file=sys.stderr)

    def warning(self, message: str) -> None:
        if not self.quiet:
            print(f"tin-refine: warning: {message}", file=sys.stderr)

    def progress(self, stage: str, fraction: float) -> None:
        if self.quiet:
            return
        now = time.perf_counter()
        if fraction <= 0.0:
            self._started[stage] = now
            if self._tty:
                print(f"\r{self._bar(stage, False)} ...", end="", file=sys.stderr, flush=True)
            return
        seconds = now - self._started.get(stage, now)
        prefix = "\r" if self._tty else ""
        print(f"{prefix}{self._bar(stage, True)} {seconds:.2f} s", file=sys.stderr)

    def _bar(self, stage: str, done: bool) -> str:
        n = max(len(self.stages), 1)
        k = self.stages.index(stage) + (1 if done else 0) if stage in self.stages else 0
        width = 20
        filled = round(width * k / n)
        return f"tin-refine: [{'#' * filled}{'.' * (width - filled)}] {stage:<7}"


def summary_json(summary: dict[str, Any]) -> str:
    return json.dumps(summary, indent=2, default=_json_default)


def write_report(args: argparse.Namespace, summary: dict[str, Any]) -> None:
    """``--report``: the JSON summary, written under the output rule like every output."""
    if getattr(args, "report", None):
        write_text_atomic(args.report, summary_json(summary) + "\n", overwrite=args.overwrite)


def write_text_atomic(path: Path, text: str, *, overwrite: bool) -> None:
    from ..io.atomic import atomic_path

    with atomic_path(path, overwrite=overwrite) as tmp:
        tmp.write_text(text, encoding="utf-8")


def reserve_outputs(
    args: argparse.Namespace, inputs: Iterable[Path], targets: Iterable[Path]
) -> list[Path]:
    """Checks every file the command will write (and ``--report``) before any work and,
    in the CLI, locks them for this run (:mod:`tin_refine.io.atomic`); returns them."""
    from ..io.atomic import OutputRun, current_run

    outputs = list(targets)
    report = getattr(args, "report", None)
    if report is not None:
        if Path(report).suffix.lower() != ".json":
            raise CliError(f"{report}: --report writes JSON: give it a .json name")
        outputs.append(Path(report))
    run = current_run() or OutputRun()  # outside the CLI: the checks, no locks kept
    inputs = list(inputs)
    for target in outputs:
        run.reserve(target, inputs, args.overwrite)
    if current_run() is None:
        run.close()
    return outputs


def need_module(name: str, purpose: str) -> None:
    """Refuses, before any work, a command whose output needs a module not installed."""
    try:
        importlib.import_module(name)
    except ImportError:
        raise CliError(missing_module_message(name, purpose)) from None


def missing_module_message(name: str, purpose: str | None = None) -> str:
    what = f"{purpose} needs" if purpose else "this needs"
    hint = IO_EXTRA if name in IO_MODULES else f"pip install {name}"
    return f"{what} the Python package {name!r}, which is not installed: {hint}"


def one_line(text: str) -> str:
    """Messages go on one line: native libraries put newlines in theirs."""
    return " ".join(text.split())


@contextlib.contextmanager
def warnings_as_lines(quiet: bool) -> Iterator[None]:
    """Python warnings from numpy, shapely, ... as one ``tin-refine: warning:`` line each
    (none with ``-q``), not as the file, line and source text Python prints."""
    previous = warnings.showwarning

    def show(message: Any, category: Any, filename: str, lineno: int, file=None, line=None):
        if not quiet:
            print(f"tin-refine: warning: {one_line(str(message))}", file=sys.stderr)

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = previous


def _json_default(value: Any) -> Any:
    import numpy as np

    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
