"""SIGINT and SIGTERM stop a build with exit 130 / 143 and one line, and leave nothing:
real processes, signalled while they read a slow input (a FIFO) and while they write; a
temporary left by SIGKILL is removed by the next run writing the same target."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pyogrio")
pytest.importorskip("pyproj")

from tin_refine.io.atomic import LOCK_SUFFIX, TMP_TAG

ROOT = Path(__file__).resolve().parents[1]
HARBOUR = ROOT / "sample_surveys" / "synthetic_harbour" / "harbour.gpkg"
EXITS = [(signal.SIGINT, 130), (signal.SIGTERM, 143)]
WORDS = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated"}


def start(*args: object) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-P", "-m", "tin_refine", *map(str, args)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_for(condition, proc: subprocess.Popen, what: str, timeout: float = 120.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        found = condition()
        if found:
            return found
        if proc.poll() is not None:
            pytest.fail(f"the build ended (exit {proc.returncode}) before {what}: {proc.stderr}")
        time.sleep(0.001)
    pytest.fail(f"no {what} within {timeout} s")


def temporaries(directory: Path, name: str) -> list[Path]:
    return [p for p in directory.iterdir() if p.name.startswith(f".{name}.") and TMP_TAG in p.name]


def stopped(proc: subprocess.Popen, sig: signal.Signals, cont: bool = False) -> tuple[int, float]:
    """Sends ``sig`` (to a process SIGSTOPped by the caller when ``cont``); the exit code
    and the seconds from the signal to the exit."""
    proc.send_signal(sig)
    started = time.monotonic()
    if cont:
        proc.send_signal(signal.SIGCONT)
    code = proc.wait(timeout=60)
    return code, time.monotonic() - started


def assert_one_line(proc: subprocess.Popen, sig: signal.Signals) -> None:
    assert proc.stderr is not None
    lines = [ln for ln in proc.stderr.read().splitlines() if ln.strip()]
    expected = f"tin-refine: {WORDS[sig]} ({sig.name}); temporary files removed"
    assert lines[-1:] == [expected], lines
    assert not any("Traceback" in ln for ln in lines), lines


@pytest.mark.parametrize(("sig", "code"), EXITS, ids=["SIGINT", "SIGTERM"])
def test_signal_while_reading_a_slow_input(sig, code, tmp_path):
    fifo = tmp_path / "slow.xyz"
    os.mkfifo(fifo)
    out = tmp_path / "out"
    out.mkdir()
    proc = start("build", fifo, "--assume-crs", "EPSG:32618", "-o", out / "t.gpkg",
                 "--report", out / "r.json", "-q")  # fmt: skip

    def reader_waiting() -> int | None:  # succeeds once the build has the FIFO open
        try:
            return os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
        except OSError:
            return None

    writer = wait_for(reader_waiting, proc, "the build opening its input")
    try:
        os.write(writer, b"x y depth\n370000 4250000 3\n")  # a start, then nothing more
        time.sleep(0.2)
        rc, seconds = stopped(proc, sig)
    finally:
        os.close(writer)
    assert rc == code
    assert seconds < 2.0, seconds
    assert_one_line(proc, sig)
    assert list(out.iterdir()) == []


@pytest.fixture(scope="module")
def big_survey(tmp_path_factory) -> Path:
    """200 000 soundings as XYZ text: a LandXML write of their TIN takes a fair fraction
    of a second, time to catch the build in its write stage."""
    rng = np.random.default_rng(14)
    xy = rng.uniform(0, 3000, (200_000, 2)) + [370_000, 4_250_000]
    path = tmp_path_factory.mktemp("big") / "big.xyz"
    with open(path, "w") as f:
        f.write("x y depth\n")
        np.savetxt(f, np.column_stack([xy, rng.uniform(1, 30, len(xy))]), fmt="%.3f")
    return path


def _frozen_in_write(survey: Path, out: Path) -> subprocess.Popen:
    """A build SIGSTOPped while its temporary output exists (retried if it was quicker)."""
    for _ in range(3):
        proc = start("build", survey, "--assume-crs", "EPSG:32618", "-o", out, "-q")
        wait_for(lambda: temporaries(out.parent, out.name), proc, "the write stage")
        proc.send_signal(signal.SIGSTOP)
        if temporaries(out.parent, out.name) and not out.exists():
            return proc
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        for p in out.parent.iterdir():
            p.unlink()
    pytest.fail("could not catch the build in its write stage")


@pytest.mark.parametrize(("sig", "code"), EXITS, ids=["SIGINT", "SIGTERM"])
def test_signal_while_writing_removes_the_temporary(sig, code, big_survey, tmp_path):
    out = tmp_path / "big.xml"
    proc = _frozen_in_write(big_survey, out)
    rc, seconds = stopped(proc, sig, cont=True)
    assert rc == code
    assert seconds < 2.0, seconds
    assert_one_line(proc, sig)
    assert list(tmp_path.iterdir()) == []


@pytest.fixture(scope="module")
def slow_engine_survey(tmp_path_factory) -> tuple[Path, Path]:
    """2 000 soundings and 40 breaklines 2 km long, 5 mm apart at angles of 1e-5 to each
    other: the engine needs over a million Steiner points, many seconds."""
    shapely = pytest.importorskip("shapely")
    import pyogrio

    rng = np.random.default_rng(5)
    x0, y0 = 370_000.0, 4_250_000.0
    lines = [
        shapely.LineString([(x0, y0 + 0.005 * i, -5.0), (x0 + 2000, y0 + 0.005 * i + 2000 * a, -5.0)])
        for i, a in enumerate(rng.uniform(-1e-5, 1e-5, 40))
    ]
    folder = tmp_path_factory.mktemp("slow_engine")
    breaklines = folder / "lines.gpkg"
    pyogrio.raw.write(
        breaklines, geometry=shapely.to_wkb(np.array(lines, dtype=object), output_dimension=3),
        field_data=[], fields=[], layer="breaklines", geometry_type="LineString Z",
        crs="EPSG:32618", driver="GPKG",
    )  # fmt: skip
    soundings = folder / "soundings.xyz"
    xy = rng.uniform(0, 2000, (2000, 2)) + [x0, y0 - 1000]
    with open(soundings, "w") as f:
        f.write("x y depth\n")
        np.savetxt(f, np.column_stack([xy, rng.uniform(1, 30, len(xy))]), fmt="%.3f")
    return soundings, breaklines


@pytest.mark.parametrize(("sig", "code"), EXITS, ids=["SIGINT", "SIGTERM"])
def test_signal_while_the_engine_runs(sig, code, slow_engine_survey, tmp_path):
    soundings, breaklines = slow_engine_survey
    out = tmp_path / "out"
    out.mkdir()
    proc = start("build", soundings, "--assume-crs", "EPSG:32618", "--breaklines",
                 f"{breaklines}:breaklines", "--breaklines-z-positive", "up",
                 "--max-steiner", "50000000", "-o", out / "t.gpkg", "--report", out / "r.json")  # fmt: skip
    assert proc.stderr is not None
    seen = []
    while not any(" snap " in line for line in seen):  # the next stage is the engine
        line = proc.stderr.readline()
        if not line:
            pytest.fail(f"the build ended before its engine stage: {seen}")
        seen.append(line)
    time.sleep(0.5)
    assert proc.poll() is None
    rc, seconds = stopped(proc, sig)
    assert rc == code
    assert seconds < 1.5, seconds
    rest = proc.stderr.read().splitlines()
    assert not any(" engine " in line for line in rest), "the engine stage finished"
    expected = f"tin-refine: {WORDS[sig]} ({sig.name}); temporary files removed"
    assert [ln for ln in rest if ln.strip()][-1:] == [expected], rest
    assert list(out.iterdir()) == []


def test_sigkill_leftovers_are_removed_by_the_next_run(big_survey, tmp_path):
    out = tmp_path / "big.xml"
    proc = _frozen_in_write(big_survey, out)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    left = sorted(p.name for p in tmp_path.iterdir())
    assert any(TMP_TAG in name for name in left), left
    assert f".big.xml{LOCK_SUFFIX}" in left
    again = subprocess.run(
        [sys.executable, "-P", "-m", "tin_refine", "build", f"{HARBOUR}:soundings", "-o",
         str(out), "-q"],
        capture_output=True, text=True, check=False, timeout=300,
    )  # fmt: skip
    assert again.returncode == 0, again.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.xml"]
