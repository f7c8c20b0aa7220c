"""What every subcommand shares: the one-line error, logging, progress and JSON output."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any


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


def emit_summary(args: argparse.Namespace, summary: dict[str, Any]) -> None:
    text = json.dumps(summary, indent=2, default=_json_default)
    if getattr(args, "report", None):
        write_text_atomic(args.report, text + "\n", overwrite=True)
    if getattr(args, "json", False):
        print(text)


def write_text_atomic(path: Path, text: str, *, overwrite: bool) -> None:
    from ..io.atomic import atomic_path

    with atomic_path(path, overwrite=overwrite) as tmp:
        tmp.write_text(text)


def _json_default(value: Any) -> Any:
    import numpy as np

    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
