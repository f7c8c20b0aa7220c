"""``tin-refine batch JOB.toml``: many surveys, each in its own ``tin-refine build`` process.

A job file lists surveys; each takes the options of ``tin-refine build`` with ``-`` written
``_``, and ``[defaults]`` applies to all. Every path in it (soundings, breaklines,
contours, coastline, boundary, hazards, coverage, output, dem, report, report_html) is
relative to the job file's directory (a ``PG:`` database or a ``/vsi...`` path is taken as
it is). Several surveys compiled by priority are a list, ``"FILE:LAYER@2"`` or tables
``{source = "FILE:LAYER", priority = 2}``::

    jobs = 2                       # surveys run at once (``--jobs`` overrides)
    timeout = 3600                 # seconds a survey may run (``--timeout`` overrides)

    [defaults]
    merge_tolerance = 0.01
    breaklines_z_positive = "up"

    [[survey]]
    name = "harbour"
    soundings = "harbour.gpkg:soundings"
    breaklines = ["harbour.gpkg:breaklines"]
    coastline = ["harbour.gpkg:coastline", "harbour.gpkg:land"]
    output = "out/harbour.gpkg"
    report = "out/harbour.json"    # that survey's JSON summary (optional)

    [[survey]]
    name = "bay"                   # two surveys, the 2024 one wins where it was made
    soundings = [{source = "bay_1998.gpkg:soundings", priority = 1},
                 {source = "bay_2024.gpkg:soundings", priority = 2}]
    coverage = ["bay_2024.gpkg:coverage@2"]
    hazards = ["US4MD81M.000"]
    output = "out/bay.gpkg"

Each survey runs in a fresh process: one that fails, crashes (a signal: SIGSEGV,
SIGKILL, ...) or runs past its timeout (stopped with SIGTERM, then SIGKILL) is reported
and the batch goes on with the next. Every survey's result (ok, its error, the crash and
its signal, the timeout) is printed as it ends and written, with the figures of those that
succeeded, to JOB.results.json beside the job file (or ``--results PATH``). The exit code
is 1 if any survey did not succeed. A mistake in the job file itself (an unknown option,
an output given twice, an output that exists without --overwrite, a missing output
directory) stops the batch before any survey starts.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..io.layers import is_gdal_source
from .common import CliError, add_log_flags, one_line, reserve_outputs, write_text_atomic
from .signals import held

_PATH_KEYS = (
    "soundings", "breaklines", "contours", "coastline", "boundary", "hazards", "coverage",
    "output", "dem", "report", "report_html",
)  # fmt: skip
_LIST_KEYS = (
    "soundings", "breaklines", "contours", "coastline", "boundary", "hazards", "coverage",
    "output",
)  # fmt: skip
_FLAG_KEYS = ("check", "overwrite")
#: Keys of a survey entry that are the batch's, not options of ``tin-refine build``.
_BATCH_KEYS = ("name", "timeout")
#: Seconds a survey stopped by its timeout gets to remove its temporaries before SIGKILL.
STOP_GRACE = 5.0
_POLL = 0.05


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "batch",
        help="run many surveys from a TOML job file, each in its own process",
        description=__doc__.split("\n\n", 1)[1] if __doc__ else None,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("job", type=Path, help="TOML job file")
    p.add_argument("-j", "--jobs", type=int, help="surveys run at once (default: the file's, or 1)")
    p.add_argument(
        "--timeout",
        type=float,
        metavar="SECONDS",
        help="stop a survey running longer than this (default: the file's `timeout`, or none)",
    )
    p.add_argument(
        "--results",
        "--report",
        dest="results",
        type=Path,
        metavar="PATH",
        help="JSON file of every survey's result (default: JOB.results.json beside the job)",
    )
    p.add_argument("--json", action="store_true", help="print the results to stdout")
    p.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    add_log_flags(p)
    p.set_defaults(run=run, done=done)


def done(args: argparse.Namespace, summary: dict[str, Any]) -> str:
    bad = [f"{r['name']}: {r['status']}" for r in summary["surveys"] if not r["ok"]]
    text = f"{len(summary['surveys'])} surveys, {len(bad)} failed"
    return text + (f" ({'; '.join(bad)})" if bad else "") + f" -> {summary['results']}"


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
    """The ``tin-refine build`` arguments of one survey entry (paths made relative to
    ``base``, the job file's directory)."""
    merged = {**defaults, **entry}
    for key in _BATCH_KEYS:
        merged.pop(key, None)
    for key in ("soundings", "output"):
        if key not in merged:
            raise CliError(f"{where}: missing {key!r}")
    argv = ["build"]
    for key, value in merged.items():
        values = value if isinstance(value, list) else [value]
        if key in ("soundings", "coverage"):
            values = [_with_priority(v, where, key) for v in values]
        if key in _PATH_KEYS:
            # A database or virtual path is no file beside the job.
            values = [str(v) if is_gdal_source(str(v)) else str(base / str(v)) for v in values]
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


def _with_priority(value: Any, where: str, key: str) -> str:
    """A survey as ``"FILE[:LAYER][@PRIORITY]"``, or a table ``{source = "...", priority =
    N}`` (the job file's list of surveys by priority)."""
    if not isinstance(value, dict):
        return str(value)
    if "source" not in value:
        raise CliError(f"{where}: a {key} table needs 'source' (and 'priority')")
    unknown = set(value) - {"source", "priority"}
    if unknown:
        raise CliError(f"{where}: unknown key {min(unknown)!r} in a {key} table")
    if "priority" not in value:
        return str(value["source"])
    return f"{value['source']}@{int(value['priority'])}"


@dataclass
class _Survey:
    name: str
    argv: list[str]
    timeout: float | None
    outputs: list[Path] = field(default_factory=list)
    proc: subprocess.Popen | None = None
    started: float = 0.0
    stdout: Any = None
    stderr: Any = None
    result: dict[str, Any] | None = None


def _timeout(value: Any, where: str) -> float | None:
    if value is None:
        return None
    try:
        seconds = float(value)
    except (TypeError, ValueError):
        raise CliError(f"{where}: timeout must be a number of seconds, got {value!r}") from None
    if not seconds > 0:
        raise CliError(f"{where}: timeout must be > 0 seconds, got {value!r}")
    return seconds


def _plan(args: argparse.Namespace, job: dict[str, Any]) -> list[_Survey]:
    """Every survey's build arguments, checked as ``tin-refine build`` checks them
    (outputs included, and no output shared by two surveys) before any survey runs."""
    from ..io.atomic import output_run
    from . import build, parser

    base = args.job.resolve().parent
    defaults = dict(job.get("defaults", {}))
    if args.overwrite:
        defaults["overwrite"] = True
    entries = job.get("survey", [])
    if not isinstance(entries, list) or not entries:
        raise CliError(f"{args.job}: no [[survey]] entries")
    # A survey's own timeout, else --timeout, else [defaults]' or the file's.
    default_timeout = args.timeout
    if default_timeout is None:
        default_timeout = defaults.get("timeout", job.get("timeout"))
    surveys = []
    # One run for all the checks: an output two surveys share is "given twice". Its
    # locks are released before the surveys start (each takes its own).
    with output_run():
        for k, entry in enumerate(entries):
            name = str(entry.get("name", f"survey {k + 1}"))
            where = f"{args.job}: {name}"
            argv = survey_argv(entry, defaults, base, where)
            timeout = _timeout(entry.get("timeout", default_timeout), where)
            usage = io.StringIO()
            try:
                with contextlib.redirect_stderr(usage):
                    parsed = parser().parse_args(argv)
            except SystemExit:
                lines = usage.getvalue().strip().splitlines()
                raise CliError(f"{where}: {lines[-1] if lines else 'bad options'}") from None
            try:
                build.grid_cli.check_dem(parsed, [])
                outputs = build.check_outputs(parsed, build.input_paths(parsed))
            except (CliError, ValueError, OSError) as exc:
                raise CliError(f"{where}: {exc}") from None
            surveys.append(_Survey(name, argv, timeout, outputs))
    return surveys


# `python -m` would put the working directory first on sys.path, so a source checkout of
# tin_refine there (without its compiled _core) would shadow the package this batch runs.
_WORKER = (
    "import sys; sys.path[0] = sys.argv.pop(1); "
    "from tin_refine.cli import main; sys.exit(main(sys.argv[1:]))"
)


def _start(survey: _Survey) -> None:
    import tin_refine

    env = dict(os.environ)
    # The worker imports this very package, wherever it was imported from.
    package_root = str(Path(tin_refine.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [package_root, env.get("PYTHONPATH")]))
    survey.stdout = tempfile.TemporaryFile()  # noqa: SIM115 - closed by _read
    survey.stderr = tempfile.TemporaryFile()  # noqa: SIM115 - closed by _read
    survey.started = time.perf_counter()
    survey.proc = subprocess.Popen(
        [sys.executable, "-c", _WORKER, package_root, *survey.argv, "-q", "--json"],
        stdin=subprocess.DEVNULL,
        stdout=survey.stdout,
        stderr=survey.stderr,
        env=env,
    )


def _stop(surveys: list[_Survey]) -> None:
    """SIGTERM to each (a worker removes its temporaries), SIGKILL after the grace."""
    alive = [s.proc for s in surveys if s.proc is not None and s.proc.poll() is None]
    for proc in alive:
        proc.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + STOP_GRACE
    for proc in alive:
        try:
            proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _read(handle: Any) -> str:
    handle.seek(0)
    text = handle.read().decode("utf-8", errors="replace")
    handle.close()
    return text


def _result(survey: _Survey, status: str | None = None) -> dict[str, Any]:
    """The result of a finished (or stopped) survey."""
    from ..io.atomic import remove_stale

    proc = survey.proc
    seconds = time.perf_counter() - survey.started if proc is not None else 0.0
    out: dict[str, Any] = {"name": survey.name, "ok": False, "seconds": seconds}
    if proc is None:
        return {**out, "status": status or "not run", "error": "not run (batch stopped)"}
    out["pid"] = proc.pid
    stdout, stderr = _read(survey.stdout), _read(survey.stderr)
    rc = proc.returncode
    if rc == 0:
        try:
            summary = json.loads(stdout)
        except ValueError:
            summary = {}
        keys = ("outputs", "soundings_read", "soundings_merged", "soundings_outside_domain",
                "steiner_added", "triangles", "notes")  # fmt: skip
        out.update(status="ok", ok=True, **{k: summary[k] for k in keys if k in summary})
    elif status == "timeout":
        out.update(status="timeout", error=f"timed out after {survey.timeout:g} s (stopped)")
    elif status == "interrupted":
        out.update(status="interrupted", error="stopped with the batch")
    elif rc < 0:
        name = _signal_name(-rc)
        out.update(status="crashed", signal=name, error=f"crashed ({name})")
    elif rc in (130, 143):
        name = _signal_name(rc - 128)
        out.update(status="interrupted", signal=name, error=f"interrupted ({name})")
    else:
        out.update(status="error", exit_code=rc, error=_error_line(stderr, rc))
    if not out["ok"]:
        for target in survey.outputs:  # what a killed worker could not remove
            remove_stale(target)
    return out


def _signal_name(number: int) -> str:
    try:
        return signal.Signals(number).name
    except ValueError:
        return f"signal {number}"


def _error_line(stderr: str, rc: int) -> str:
    lines = [ln.strip() for ln in stderr.splitlines() if ln.strip()]
    for prefix in ("tin-refine: error: ", "tin-refine: internal error: "):
        picked = [ln for ln in lines if ln.startswith(prefix)]
        if picked:
            text = picked[-1][len(prefix) :]
            return text if "internal" not in prefix else f"internal error: {text}"
    return one_line(lines[-1]) if lines else f"exited with code {rc}"


def _report(survey: dict[str, Any], quiet: bool) -> None:
    if quiet:
        return
    if survey["ok"]:
        status = "ok"
        if survey.get("soundings_outside_domain"):
            status += f", {survey['soundings_outside_domain']} soundings outside the domain"
    else:
        status = f"{survey['status'].upper()}: {survey['error']}"
    print(f"tin-refine: {survey['name']}: {status} ({survey['seconds']:.2f} s)", file=sys.stderr)


def run(args: argparse.Namespace) -> dict[str, Any]:
    from ..io.atomic import current_run, signals_deferred

    job = _load(args.job)
    surveys = _plan(args, job)
    results_path = args.results or args.job.with_name(args.job.stem + ".results.json")
    if results_path.suffix.lower() != ".json":
        raise CliError(f"{results_path}: the results are JSON: give them a .json name")
    reserve_outputs(args, [args.job], [results_path])
    n_jobs = args.jobs or int(job.get("jobs", 1))
    n_jobs = max(1, min(n_jobs, len(surveys), os.cpu_count() or 1))
    started = time.perf_counter()
    pending = deque(surveys)
    running: list[_Survey] = []

    def summary() -> dict[str, Any]:
        ordered = [s.result or _result(s) for s in surveys]
        failed = sum(not r["ok"] for r in ordered)
        return {
            "job": str(args.job),
            "results": str(results_path),
            "jobs": n_jobs,
            "surveys": ordered,
            "failed": failed,
            "seconds": time.perf_counter() - started,
            "exit_code": 1 if failed else 0,
        }

    try:
        while pending or running:
            while pending and len(running) < n_jobs:
                with held():  # a worker started is a worker recorded, to be stopped
                    survey = pending.popleft()
                    _start(survey)
                    running.append(survey)
            time.sleep(_POLL)
            for survey in list(running):
                assert survey.proc is not None
                late = (
                    survey.timeout is not None
                    and time.perf_counter() - survey.started > survey.timeout
                )
                if survey.proc.poll() is None and not late:
                    continue
                status = None
                if survey.proc.poll() is None:
                    _stop([survey])
                    status = "timeout"
                running.remove(survey)
                survey.result = _result(survey, status)
                _report(survey.result, args.quiet)
    except BaseException:
        # A signal (or a bug) stops the batch: the running surveys are stopped, and the
        # results so far are written before the exception goes on.
        with signals_deferred():
            _stop(running)
            for survey in running:
                survey.result = _result(survey, "interrupted")
            write_text_atomic(results_path, _json(summary()), overwrite=args.overwrite)
            run_outputs = current_run()
            if run_outputs is not None:
                run_outputs.commit()
        raise
    final = summary()
    write_text_atomic(results_path, _json(final), overwrite=args.overwrite)
    return final


def _json(summary: dict[str, Any]) -> str:
    return json.dumps(summary, indent=2) + "\n"
