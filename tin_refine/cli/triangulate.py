"""``tin-refine triangulate``: points and segments from an .npz file, a TIN out."""

from __future__ import annotations

import argparse
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .. import api
from ..io.atomic import atomic_path
from ..quality import quality as tin_quality
from ..validation import validate
from .common import CliError, add_output_flags, reserve_outputs


def add_parser(sub: Any) -> None:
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
    add_output_flags(tri)
    tri.set_defaults(run=run, done=done)


def done(args: argparse.Namespace, summary: dict[str, Any]) -> str:
    return (
        f"{summary['points_read']} points, {summary['segments_read']} segments "
        f"-> {summary['triangles']} triangles, {summary['steiner_added']} Steiner points "
        f"({args.method}, {summary['timings']['total']:.3f} s) -> {args.output}"
    )


def _load_npz(path: Path) -> dict[str, np.ndarray]:
    if not path.exists():
        raise CliError(f"{path}: no such file")
    if not zipfile.is_zipfile(path):  # np.load would take it for a pickle or a bare .npy
        raise CliError(f"{path}: not an .npz file (numpy.savez writes one)")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except Exception as exc:  # noqa: BLE001 - zipfile, pickle and OS errors alike
        raise CliError(f"{path}: not a readable .npz file ({exc})") from None
    if "points" not in arrays:
        raise CliError(f"{path}: has no array 'points' (has: {', '.join(arrays) or 'none'})")
    return arrays


def write_npz_atomic(output: Path, arrays: dict[str, np.ndarray], *, overwrite: bool) -> None:
    """Writes ``arrays`` through :func:`~tin_refine.io.atomic.atomic_path`, so a failure
    never leaves a partial file under the output's name."""
    with atomic_path(output, overwrite=overwrite) as tmp, open(tmp, "wb") as handle:
        np.savez_compressed(handle, **arrays)


def run(args: argparse.Namespace) -> dict[str, Any]:
    if args.output.suffix.lower() != ".npz":
        raise CliError(f"{args.output}: triangulate writes .npz: give it a .npz name")
    reserve_outputs(args, [args.input], [args.output])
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
    write_npz_atomic(args.output, arrays, overwrite=args.overwrite)
    return summary
