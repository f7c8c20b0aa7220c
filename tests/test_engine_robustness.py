"""The engine never returns a wrong mesh and never hangs (issue 13).

* every regression case kept in ``tests/data/engine_regressions.json`` (the inputs of the
  issue and every failure found since) gives a valid mesh, or where stated a budget stop;
* the hard input families of ``fuzz_families.py``, also rotated, at UTM magnitude and
  scaled, give valid meshes (validate() and the independent exact checker), seeds drawn by
  hypothesis;
* validate() checks the engine's definition, points lying exactly on a segment included;
* a running call stops within about a second on SIGINT, on a SIGTERM handler that raises,
  and on ``timeout=``;
* the default budget grows with the input's geometry, and a budget stop says where.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path
from typing import Any

import fuzz_families
import numpy as np
import pytest
import support
from hypothesis import given
from hypothesis import strategies as st

import tin_refine

DATA = Path(__file__).resolve().parent / "data"
SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "peer-meshers" / "cases"


def _regressions() -> list[dict[str, Any]]:
    return json.loads((DATA / "engine_regressions.json").read_text())["cases"]


def _arrays(case: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    points = np.array([[float.fromhex(v) for v in p] for p in case["points"]], dtype=np.float64)
    segments = np.array(case["segments"], dtype=np.int64).reshape(-1, 2)
    return points, segments


REGRESSIONS = _regressions()


@pytest.mark.parametrize("case", REGRESSIONS, ids=[c["name"] for c in REGRESSIONS])
def test_regression_case(case: dict[str, Any], method: str) -> None:
    points, segments = _arrays(case)
    expect = case["expect"][method]
    try:
        tin = support.triangulate(points, segments, method, timeout=120.0)
    except tin_refine.SteinerBudgetError:
        assert expect == "valid_or_budget", f"{case['name']}: budget stop"
        return
    # The independent exact checker runs in Python: on meshes of hundreds of thousands of
    # vertices (bisection of the band) validate() alone.
    support.assert_valid(tin, points, segments, use_exact=len(tin.vertices) < 50_000)


@pytest.mark.parametrize("method", tin_refine.api.METHODS)
@pytest.mark.parametrize("family", list(fuzz_families.FAMILIES))
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.sampled_from([6, 12, 40]),
    how=st.sampled_from(fuzz_families.TRANSFORMS),
)
def test_hard_families_give_valid_meshes(family: str, method: str, seed: int, n: int, how: str) -> None:
    points, segments = fuzz_families.make(family, seed, n, how)
    try:
        tin = support.triangulate(points, segments, method, timeout=60.0)
    except ValueError as exc:  # documented input errors (fewer than 3 points, collinear)
        assert "collinear" in str(exc) or "at least 3" in str(exc), str(exc)
        return
    support.assert_valid(tin, points, segments)


def test_validate_sees_a_chain_that_skips_a_point_exactly_on_its_segment() -> None:
    # Issue 13 case 4: segment 3-4 passes exactly through point 0; a chain 3 -> 2 -> 4
    # through the near point 2 (3.6e-12 off) skips it. The engine's mesh is right; with
    # its constraint edges replaced by that chain, validate() must say so.
    case = next(c for c in REGRESSIONS if c["name"] == "blind_spot")
    points, segments = _arrays(case)
    tin = tin_refine.conforming_delaunay(points, segments)
    report = tin_refine.validate(tin, points, segments)
    assert report.is_valid, report.problems
    edges = {tuple(sorted(e)) for t in tin.triangles.tolist() for e in zip(t, t[1:] + t[:1])}
    skipping = np.array([[1, 4], [2, 3], [2, 4]])
    assert all(tuple(e) in edges for e in skipping.tolist()), "the skipping chain is in the mesh"
    bad = dataclasses.replace(tin, constraint_edges=skipping)
    report = tin_refine.validate(bad, points, segments)
    assert not report.is_valid
    assert report.uncovered_segments == 1
    assert "input segment 1 (3, 4)" in report.problems[0]
    assert "lying exactly on it" in report.problems[0]


def hairline_band(k: int = 12, seed: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """``k`` unit-long lines across a band a nanometre wide, crossing each other at angles
    of 1e-9: features far closer than any survey resolves, yet farther apart than the snap
    distance, so refinement must separate them (millions of points, many seconds)."""
    rng = np.random.default_rng(seed)
    y0, y1 = rng.uniform(0, 1e-9, k), rng.uniform(0, 1e-9, k)
    x0, x1 = rng.uniform(0, 0.01, k), 1 - rng.uniform(0, 0.01, k)
    points = np.vstack([np.c_[x0, y0], np.c_[x1, y1], [[0.5, 3.0], [0.5, -3.0]]])
    return points, np.c_[np.arange(k), np.arange(k) + k].astype(np.int64)


def test_timeout_stops_a_long_call() -> None:
    points, segments = hairline_band()
    t0 = time.perf_counter()
    with pytest.raises(tin_refine.TimeLimitError, match="time limit of 0.5 s"):
        tin_refine.conforming_delaunay(points, segments, max_steiner=20_000_000, timeout=0.5)
    assert time.perf_counter() - t0 < 3.0
    with pytest.raises(tin_refine.InputError, match="timeout"):
        tin_refine.conforming_delaunay(points, segments, timeout=-1.0)


def test_cancel_stops_a_long_call_on_a_worker_thread() -> None:
    # A QGIS task runs the engine off the main thread, where signals never arrive: its
    # feedback's isCanceled is what must stop the call.
    points, segments = hairline_band()
    polls: list[float] = []
    outcome: dict[str, Any] = {}

    def cancel() -> bool:
        polls.append(time.perf_counter())
        return polls[-1] - polls[0] > 0.5

    def run() -> None:
        try:
            tin_refine.conforming_delaunay(points, segments, max_steiner=20_000_000, cancel=cancel)
        except BaseException as exc:  # noqa: BLE001 - the test inspects what it was
            outcome["raised"] = exc
        outcome["ended"] = time.perf_counter()

    worker = threading.Thread(target=run)
    worker.start()
    worker.join(timeout=30)
    assert not worker.is_alive()
    assert isinstance(outcome.get("raised"), tin_refine.Cancelled), outcome
    assert len(polls) > 10, "the engine polled cancel() too rarely"
    assert outcome["ended"] - polls[0] < 1.5


def test_an_exception_of_cancel_is_the_calls_error() -> None:
    points, segments = hairline_band()

    def cancel() -> bool:
        raise LookupError("the caller's own")

    with pytest.raises(LookupError, match="the caller's own"):
        tin_refine.conforming_delaunay(points, segments, max_steiner=20_000_000, cancel=cancel)
    with pytest.raises(tin_refine.Cancelled):
        tin_refine.delaunay(np.random.default_rng(2).uniform(size=(200_000, 2)), cancel=lambda: True)


def test_a_hairline_band_stops_at_its_default_budget_in_seconds() -> None:
    # The default budget's ceiling (64 per input item and a million more) is what ends it.
    points, segments = hairline_band()
    t0 = time.perf_counter()
    with pytest.raises(tin_refine.SteinerBudgetError) as stop:
        tin_refine.conforming_delaunay(points, segments)
    assert time.perf_counter() - t0 < 30.0
    message = str(stop.value)
    assert f"segment {stop.value.segment}" in message and "piece between vertices" in message
    ceiling = 64 * (len(points) + len(segments)) + 1_000_000
    assert stop.value.tin.stats["steiner_budget"] == ceiling


# A call that runs for many seconds unless interrupted: refinement of the band (step
# "refine") or the Delaunay triangulation of a few million points ("delaunay").
_LONG_CALL = textwrap.dedent(
    """
    import signal, sys
    import numpy as np
    import tin_refine
    stage = sys.argv[1]
    if len(sys.argv) > 2:  # a SIGTERM handler that raises, as the CLI installs
        def stop(signum, frame):
            raise SystemExit(143)
        signal.signal(signal.SIGTERM, stop)
    if stage == "refine":  # hairline_band() of the test module
        rng = np.random.default_rng(5)
        k = 12
        y0, y1 = rng.uniform(0, 1e-9, k), rng.uniform(0, 1e-9, k)
        x0, x1 = rng.uniform(0, 0.01, k), 1 - rng.uniform(0, 0.01, k)
        points = np.vstack([np.c_[x0, y0], np.c_[x1, y1], [[0.5, 3.0], [0.5, -3.0]]])
        segments = np.c_[np.arange(k), np.arange(k) + k]
        print("ready", flush=True)
        tin_refine.conforming_delaunay(points, segments, max_steiner=20_000_000)
    else:
        points = np.random.default_rng(1).uniform(0, 1000, size=(4_000_000, 2))
        print("ready", flush=True)
        for _ in range(20):
            tin_refine.delaunay(points)
    print("finished", flush=True)
    """
)


@pytest.mark.parametrize("stage", ["refine", "delaunay"])
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_a_running_call_within_a_second(stage: str, signum: int) -> None:
    args = [sys.executable, "-P", "-c", _LONG_CALL, stage]
    if signum == signal.SIGTERM:
        args.append("handler")
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == b"ready"
        time.sleep(1.0)  # well inside the engine call
        assert proc.poll() is None, "the call ended before the signal"
        sent = time.perf_counter()
        proc.send_signal(signum)
        proc.wait(timeout=30)
        elapsed = time.perf_counter() - sent
    finally:
        proc.kill()
    out = proc.stdout.read()
    err = proc.stderr.read() if proc.stderr else b""
    assert b"finished" not in out
    if signum == signal.SIGINT:
        assert b"KeyboardInterrupt" in err, err[-500:]
    else:
        assert proc.returncode == 143, (proc.returncode, err[-500:])
    assert elapsed < 1.5, f"stopped {elapsed:.2f} s after the signal"


def test_a_near_concurrent_star_of_190_rays_ends_with_a_budget_stop_not_a_loop() -> None:
    # 190 segments through nearly the same point at random angles, rotated: 18 000
    # crossings a few nanometres apart, no shared apex. ETCM's fan searches cross ever
    # more fan points here (the work budget counts them), and two pieces could each hold
    # the other's end "between" theirs (cut at one, then the other, forever): the call
    # never returned before. Triangle fails on it ("topological inconsistency").
    points, segments = fuzz_families.make("concurrent_star", 2, 400, "rotate")
    with pytest.raises(tin_refine.SteinerBudgetError, match=r"work budget .* segment \d+"):
        tin_refine.conforming_delaunay(points, segments, timeout=120.0)


@pytest.mark.skipif(not (SHARED / "cdt_debug2.npz").exists(), reason="../shared peer inputs absent")
def test_the_default_budget_grows_for_an_input_that_needs_it() -> None:
    # CDT's regression input: 10 000 points, 10 000 segments, no crossings; ETCM needs about
    # 340 000 Steiner points, more than the starting budget 10 (N + M) + 100 000.
    data = np.load(SHARED / "cdt_debug2.npz")
    points, segments = data["points"], data["segments"]
    tin = support.triangulate(points, segments, "etcm", timeout=300.0)
    floor = 10 * (len(points) + len(segments)) + 100_000
    assert tin.n_steiner > floor
    assert tin.stats["steiner_budget"] > tin.n_steiner
    support.assert_valid(tin, points, segments, use_exact=False)
