"""The ``tin-refine`` command line.

Subcommands are verbs. Data and ``--json`` summaries go to stdout, logs to stderr. Exit
codes: 0 ok, 1 failure, 2 usage. Outputs are written to a temporary file beside the target
and renamed into place; an existing output is replaced only with ``--overwrite``, and an
input is never overwritten.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import api
from .errors import TinRefineError
from .quality import quality as tin_quality
from .validation import validate


class CliError(Exception):
    """A failure to report as one line (exit code 1)."""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tin-refine", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    tri = sub.add_parser(
        "triangulate",
        help="conforming Delaunay TIN of points and segments from an .npz file",
        description="Reads POINTS.npz (arrays 'points' (N, 2) and optionally 'segments' "
        "(M, 2) and 'z' (N,)), writes OUT.npz with vertices, triangles, constraint edges "
        "and (when given) z of every input vertex.",
    )
    tri.add_argument("input", type=Path, help="input .npz with 'points' and 'segments'")
    tri.add_argument("-o", "--output", type=Path, required=True, help="output .npz")
    tri.add_argument(
        "--method", choices=api.METHODS, default="etcm", help="refinement method (default: etcm)"
    )
    tri.add_argument(
        "--max-steiner", type=int, default=None, help="Steiner budget (default: 10·(N+M) + 100 000)"
    )
    tri.add_argument(
        "--check",
        action="store_true",
        help="validate the TIN with exact predicates; fail if invalid",
    )
    tri.add_argument("--report", type=Path, help="write the JSON summary to this file")
    tri.add_argument("--json", action="store_true", help="print the JSON summary to stdout")
    tri.add_argument("--overwrite", action="store_true", help="replace an existing output")
    tri.add_argument("-q", "--quiet", action="store_true", help="no log lines on stderr")
    tri.add_argument("-v", "--verbose", action="store_true", help="tracebacks on error")
    return parser


def _load_npz(path: Path) -> dict[str, np.ndarray]:
    if not path.exists():
        raise CliError(f"{path}: no such file")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except Exception as exc:  # noqa: BLE001 - zipfile, pickle and OS errors alike
        raise CliError(f"{path}: not a readable .npz file ({exc})") from None
    if "points" not in arrays:
        raise CliError(f"{path}: has no array 'points' (has: {', '.join(arrays) or 'none'})")
    return arrays


def _check_output(output: Path, inputs: Sequence[Path], overwrite: bool) -> None:
    for source in inputs:
        if source.exists() and output.exists() and os.path.samefile(source, output):
            raise CliError(f"{output}: is an input; refusing to overwrite it")
    if output.exists() and not overwrite:
        raise CliError(f"{output}: exists (use --overwrite to replace it)")
    if not output.parent.exists():
        raise CliError(f"{output.parent}: output folder does not exist")


def write_npz_atomic(output: Path, arrays: dict[str, np.ndarray]) -> None:
    """Writes to a temporary file beside ``output`` and renames it into place, so a
    failure never leaves a partial file under the output's name."""
    fd, tmp = tempfile.mkstemp(prefix=f".{output.name}.", suffix=".tmp", dir=output.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            np.savez_compressed(handle, **arrays)
        os.replace(tmp, output)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _triangulate(args: argparse.Namespace) -> dict[str, Any]:
    _check_output(args.output, [args.input], args.overwrite)
    data = _load_npz(args.input)
    points, segments = data["points"], data.get("segments")
    started = time.perf_counter()
    tin = api.conforming_delaunay(
        points, segments, method=args.method, max_steiner=args.max_steiner
    )
    seconds = time.perf_counter() - started
    summary: dict[str, Any] = {
        "input": str(args.input),
        "output": str(args.output),
        "method": args.method,
        "points_read": int(tin.n_input),
        "segments_read": 0 if segments is None else len(segments),
        "vertices": tin.n_vertices,
        "triangles": tin.n_triangles,
        "constraint_edges": len(tin.constraint_edges),
        "steiner_added": tin.n_steiner,
        "crossing_vertices": tin.n_crossing_vertices,
        "stats": tin.stats,
        "timings": {**tin.timings, "total": seconds},
        "quality": tin_quality(tin),
    }
    if args.check:
        report = validate(tin, points, segments)
        summary["valid"] = report.is_valid
        if not report.is_valid:
            raise CliError(f"{args.input}: TIN failed validation: {report.problems[0]}")
    arrays = {
        "vertices": tin.vertices,
        "triangles": tin.triangles,
        "constraint_edges": tin.constraint_edges,
        "constraint_edge_segment": tin.constraint_edge_segment,
        "duplicate_of": tin.duplicate_of,
    }
    if "z" in data:
        arrays["input_z"] = np.asarray(data["z"], dtype=np.float64)
    write_npz_atomic(args.output, arrays)
    return summary


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        summary = _triangulate(args)
    except (CliError, TinRefineError, ValueError, OSError) as exc:
        if args.verbose:
            raise
        print(f"tin-refine: error: {exc}", file=sys.stderr)
        return 1
    except Exception as exc:  # a bug: still one line unless --verbose
        if args.verbose:
            raise
        print(f"tin-refine: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    text = json.dumps(summary, indent=2)
    if args.report:
        args.report.write_text(text + "\n")
    if args.json:
        print(text)
    if not args.quiet:
        print(
            f"tin-refine: {summary['points_read']} points, {summary['segments_read']} segments "
            f"-> {summary['triangles']} triangles, {summary['steiner_added']} Steiner points "
            f"({args.method}, {summary['timings']['total']:.3f} s) -> {args.output}",
            file=sys.stderr,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
