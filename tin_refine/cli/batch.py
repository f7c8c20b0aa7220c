"""``tin-refine batch JOB.toml``: many surveys, one output each, in worker processes.

A job file lists surveys; each takes the options of ``tin-refine build`` with ``-`` written
``_``, and ``[defaults]`` applies to all. Paths are relative to the job file::

    jobs = 2                       # worker processes (``--jobs`` overrides)

    [defaults]
    merge_tolerance = 0.01
    breaklines_z_positive = "up"

    [[survey]]
    name = "harbour"
    soundings = "harbour.gpkg:soundings"
    breaklines = ["harbour.gpkg:breaklines"]
    coastline = ["harbour.gpkg:coastline", "harbour.gpkg:land"]
    output = "out/harbour.gpkg"

A failing survey is reported and the others go on; the exit code is 1 if any failed.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from .common import CliError, add_output_flags

_PATH_KEYS = ("soundings", "breaklines", "contours", "coastline", "boundary", "output")
_LIST_KEYS = _PATH_KEYS
_FLAG_KEYS = ("check", "overwrite")


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "batch",
        help="run many surveys from a TOML job file, in parallel",
        description=__doc__.split("\n\n", 1)[1] if __doc__ else None,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("job", type=Path, help="TOML job file")
    p.add_argument("-j", "--jobs", type=int, help="worker processes (default: the file's, or 1)")
    add_output_flags(p)
    p.set_defaults(run=run, done=done)


def done(args: argparse.Namespace, summary: dict[str, Any]) -> str:
    failed = [r["name"] for r in summary["surveys"] if not r["ok"]]
    text = f"{len(summary['surveys'])} surveys, {len(failed)} failed"
    return text + (f" ({', '.join(failed)})" if failed else "")


def _load(job: Path) -> dict[str, Any]:
    if not job.is_file():
        raise CliError(f"{job}: no such file")
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.9/3.10
        import tomli as tomllib
    try:
        return tomllib.loads(job.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise CliError(f"{job}: not valid TOML: {exc}") from None


def survey_argv(
    entry: dict[str, Any], defaults: dict[str, Any], base: Path, where: str
) -> list[str]:
    """The ``tin-refine build`` arguments of one survey entry."""
    merged = {**defaults, **entry}
    merged.pop("name", None)
    for key in ("soundings", "output"):
        if key not in merged:
            raise CliError(f"{where}: missing {key!r}")
    argv = ["build"]
    for key, value in merged.items():
        values = value if isinstance(value, list) else [value]
        if key in _PATH_KEYS:
            values = [str(base / str(v)) for v in values]
        if key == "soundings":
            argv[1:1] = values
            continue
        flag = "--" + key.replace("_", "-")
        if key in _FLAG_KEYS:
            if value:
                argv.append(flag)
            continue
        if key not in _LIST_KEYS and len(values) != 1:
            raise CliError(f"{where}: {key!r} takes one value")
        for v in values:
            argv.extend([flag, str(v)])
    return argv


def _run_one(name: str, argv: list[str]) -> dict[str, Any]:
    """Runs one survey in a worker; never raises (the failure is the result)."""
    from ..errors import TinRefineError
    from . import parser

    started = time.perf_counter()
    try:
        args = parser().parse_args([*argv, "--quiet"])
        summary = args.run(args)
        return {
            "name": name,
            "ok": True,
            "outputs": summary["outputs"],
            "soundings_read": summary["soundings_read"],
            "soundings_merged": summary["soundings_merged"],
            "steiner_added": summary["steiner_added"],
            "triangles": summary["triangles"],
            "seconds": time.perf_counter() - started,
        }
    except SystemExit as exc:  # argparse rejected the entry's options
        error = f"bad options (argparse exit {exc.code})"
    except (CliError, TinRefineError, ValueError, OSError) as exc:
        error = str(exc)
    except Exception as exc:  # noqa: BLE001 - a bug in one survey must not stop the batch
        error = f"internal error: {type(exc).__name__}: {exc}"
    return {"name": name, "ok": False, "error": error, "seconds": time.perf_counter() - started}


def run(args: argparse.Namespace) -> dict[str, Any]:
    job = _load(args.job)
    base = args.job.resolve().parent
    defaults = dict(job.get("defaults", {}))
    if args.overwrite:
        defaults["overwrite"] = True
    entries = job.get("survey", [])
    if not isinstance(entries, list) or not entries:
        raise CliError(f"{args.job}: no [[survey]] entries")
    work = []
    for k, entry in enumerate(entries):
        name = str(entry.get("name", f"survey {k + 1}"))
        work.append((name, survey_argv(entry, defaults, base, f"{args.job}: {name}")))
    n_jobs = args.jobs or int(job.get("jobs", 1))
    n_jobs = max(1, min(n_jobs, len(work), os.cpu_count() or 1))
    started = time.perf_counter()
    if n_jobs == 1:
        results = [_run_one(name, argv) for name, argv in work]
    else:
        # spawn: a clean interpreter per worker (no forked GDAL state).
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=n_jobs, mp_context=context) as pool:
            futures = [pool.submit(_run_one, name, argv) for name, argv in work]
            results = [f.result() for f in futures]
    if not args.quiet:
        for r in results:
            status = "ok" if r["ok"] else f"FAILED: {r['error']}"
            print(f"tin-refine: {r['name']}: {status} ({r['seconds']:.2f} s)", file=sys.stderr)
    failed = sum(not r["ok"] for r in results)
    return {
        "job": str(args.job),
        "jobs": n_jobs,
        "surveys": results,
        "failed": failed,
        "seconds": time.perf_counter() - started,
        "exit_code": 1 if failed else 0,
    }
