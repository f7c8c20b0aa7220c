"""End-to-end benchmark of ``tin-refine build`` (issue 3's target; not run by CI).

    python benchmarks/pipeline_benchmark.py [--soundings 1000000] [--breaklines 1000]
                                           [--repeat 1] [--out benchmarks/results]

Makes a survey GeoPackage (cached in ``benchmarks/_work/``): survey lines of soundings over
a 10 km square with a ``depth`` field, plus 2-D breaklines (random short polylines, some
crossing, so noding has work), EPSG:32618. Then runs ``tin-refine build SOUNDINGS
--breaklines ... -o OUT.gpkg --report R.json`` in a fresh process per run and prints the
stage timings, soundings per second end to end, and the peak memory of the build process
(``ru_maxrss`` of the build process itself). Writes ``pipeline_benchmark.md`` and ``.json`` to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
WORK = HERE / "_work"
SIZE = 10_000.0
ORIGIN = (360_000.0, 4_240_000.0)


def make_survey(path: Path, n_soundings: int, n_breaklines: int, seed: int = 7) -> None:
    import pyogrio.raw
    import shapely

    rng = np.random.default_rng(seed)
    n_lines = round(np.sqrt(n_soundings))
    per_line = int(np.ceil(n_soundings / n_lines))
    x = np.repeat(np.linspace(5.0, SIZE - 5.0, n_lines), per_line)[:n_soundings]
    y = np.tile(np.linspace(5.0, SIZE - 5.0, per_line), n_lines)[:n_soundings]
    x = x + rng.normal(0.0, 0.8, n_soundings)
    y = y + rng.normal(0.0, 0.8, n_soundings)
    depth = 20.0 + 10.0 * np.sin(x / 900.0) * np.cos(y / 1300.0) + 0.002 * x
    depth = np.round(depth + rng.normal(0.0, 0.05, n_soundings), 2)
    xy = np.column_stack([x + ORIGIN[0], y + ORIGIN[1]])
    if path.exists():
        path.unlink()
    pyogrio.raw.write(
        str(path),
        shapely.to_wkb(shapely.points(xy)),
        field_data=[depth],
        fields=["depth"],
        layer="soundings",
        driver="GPKG",
        geometry_type="Point",
        crs="EPSG:32618",
        layer_options={"SPATIAL_INDEX": "NO"},
    )
    lines = []
    for _ in range(n_breaklines):
        start = rng.uniform(200.0, SIZE - 200.0, 2)
        heading = rng.uniform(0.0, 2 * np.pi)
        steps = rng.normal(0.0, 0.3, 9).cumsum() + heading
        pts = start + np.concatenate(
            [
                [[0.0, 0.0]],
                np.cumsum(20.0 * np.column_stack([np.cos(steps), np.sin(steps)]), axis=0),
            ]
        )
        lines.append(shapely.linestrings(pts + ORIGIN))
    pyogrio.raw.write(
        str(path),
        shapely.to_wkb(np.array(lines)),
        field_data=[np.arange(n_breaklines, dtype=np.int32)],
        fields=["id"],
        layer="breaklines",
        driver="GPKG",
        geometry_type="LineString",
        crs="EPSG:32618",
        append=True,
    )


_CHILD = (
    "import resource, sys\n"
    "from tin_refine.cli import main\n"
    "code = main(sys.argv[1:])\n"
    "print('PEAK_RSS_KIB=%d' % resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)\n"
    "sys.exit(code)\n"
)


def run_build(survey: Path, out_dir: Path, cli: list[str]) -> dict:
    out = out_dir / "tin.gpkg"
    report = out_dir / "report.json"
    for p in (out, report):
        if p.exists():
            p.unlink()
    argv = [
        *cli,
        "build",
        f"{survey}:soundings",
        "--breaklines",
        f"{survey}:breaklines",
        "-o",
        str(out),
        "--report",
        str(report),
        "-q",
    ]
    started = time.perf_counter()
    proc = subprocess.run(argv, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - started
    if proc.returncode != 0:
        raise SystemExit(f"build failed: {proc.stderr.strip()}")
    peak_kib = float(proc.stderr.rsplit("PEAK_RSS_KIB=", 1)[1].split()[0])
    rep = json.loads(report.read_text())
    return {
        "wall_s": wall,
        "peak_rss_mb": peak_kib / 1024.0,
        "output_mb": out.stat().st_size / 1e6,
        "report": rep,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--soundings", type=int, default=1_000_000)
    ap.add_argument("--breaklines", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--out", type=Path, default=HERE / "results")
    ap.add_argument("--keep", action="store_true", help="keep the output TIN")
    args = ap.parse_args()

    WORK.mkdir(exist_ok=True)
    survey = WORK / f"survey_{args.soundings}_{args.breaklines}.gpkg"
    if not survey.exists():
        t = time.perf_counter()
        make_survey(survey, args.soundings, args.breaklines)
        print(f"made {survey.name} in {time.perf_counter() - t:.1f} s", file=sys.stderr)
    # The build runs in a fresh interpreter that reports its own peak resident memory.
    cli = [sys.executable, "-P", "-c", _CHILD]
    out_dir = Path(tempfile.mkdtemp(prefix="tin-bench-", dir=WORK))
    runs = []
    try:
        for _ in range(args.repeat):
            runs.append(run_build(survey, out_dir, cli))
    finally:
        if not args.keep:
            shutil.rmtree(out_dir, ignore_errors=True)
    best = min(runs, key=lambda r: r["wall_s"])
    rep = best["report"]
    t = rep["timings"]
    rows = [
        ("soundings", f"{rep['soundings_read']:,}"),
        ("breaklines", f"{args.breaklines:,}"),
        ("steiner points added", f"{rep['steiner_added']:,}"),
        ("crossing vertices", f"{rep['crossing_vertices']:,}"),
        ("triangles written", f"{rep['triangles']:,}"),
        ("read (s)", f"{t['read']:.2f}"),
        *((f"{k} (s)", f"{t[k]:.2f}") for k in ("merge", "snap", "engine", "z", "domain")),
        ("pipeline total (s)", f"{t['total']:.2f}"),
        ("write GeoPackage (s)", f"{t['write']:.2f}"),
        ("end to end in the CLI (s)", f"{t['total_with_io']:.2f}"),
        ("process wall time (s)", f"{best['wall_s']:.2f}"),
        ("soundings / s (process wall)", f"{rep['soundings_read'] / best['wall_s']:,.0f}"),
        ("soundings / s (CLI end to end)", f"{rep['soundings_read'] / t['total_with_io']:,.0f}"),
        ("peak memory (MB)", f"{best['peak_rss_mb']:.0f}"),
        ("peak bytes / output vertex", f"{best['peak_rss_mb'] * 2**20 / rep['vertices']:.0f}"),
        ("output size (MB)", f"{best['output_mb']:.0f}"),
    ]
    import numpy
    import pyogrio

    machine = (
        f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"numpy {numpy.__version__}, pyogrio {pyogrio.__version__} (GDAL {pyogrio.__gdal_version_string__})"
    )
    md = [
        "# tin-refine build: end to end",
        "",
        f"Machine: {machine}. Best of {args.repeat} run(s).",
        "",
        "| figure | value |",
        "|---|---|",
        *(f"| {k} | {v} |" for k, v in rows),
        "",
    ]
    text = "\n".join(md)
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "pipeline_benchmark.md").write_text(text)
    (args.out / "pipeline_benchmark.json").write_text(
        json.dumps({"machine": machine, "runs": runs}, indent=2, default=str)
    )


if __name__ == "__main__":
    main()
