"""``tin-refine batch``: every survey in its own process; a crash (SIGKILL, as the OOM
killer sends) and a timeout are reported and the batch goes on; results in a JSON file
beside the job; every path relative to the job file; the per-survey report written."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pyogrio = pytest.importorskip("pyogrio")
pytest.importorskip("pyproj")

from tin_refine.io.atomic import LOCK_SUFFIX, TMP_TAG

ROOT = Path(__file__).resolve().parents[1]
HARBOUR = ROOT / "sample_surveys" / "synthetic_harbour" / "harbour.gpkg"


def batch(*args: object, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-P", "-m", "tin_refine", "batch", *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=cwd,
    )


def worker_reading(path: Path, timeout: float = 120.0) -> int:
    """The PID of the survey worker whose command line names ``path``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for entry in os.listdir("/proc"):
            if not entry.isdigit():
                continue
            try:
                cmdline = Path(f"/proc/{entry}/cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if str(path).encode() in cmdline and b"build" in cmdline:
                return int(entry)
        time.sleep(0.02)
    pytest.fail(f"no worker reading {path}")


def leftovers(directory: Path) -> list[str]:
    return sorted(
        p.name for p in directory.rglob("*") if TMP_TAG in p.name or LOCK_SUFFIX in p.name
    )


@pytest.fixture
def dirs(tmp_path: Path) -> tuple[Path, Path]:
    """The job's directory (with ``out/``) and another working directory."""
    job, elsewhere = tmp_path / "job", tmp_path / "elsewhere"
    (job / "out").mkdir(parents=True)
    elsewhere.mkdir()
    return job, elsewhere


def test_a_crash_and_a_timeout_are_reported_and_the_batch_goes_on(dirs):
    job, elsewhere = dirs
    for name in ("crash.xyz", "slow.xyz"):
        os.mkfifo(job / name)  # a worker reading one waits until it is killed or stopped
    (job / "night.toml").write_text(
        f"""
jobs = 1
[defaults]
assume_crs = "EPSG:32618"

[[survey]]
name = "crasher"
soundings = "crash.xyz"
output = "out/crash.gpkg"

[[survey]]
name = "sleeper"
soundings = "slow.xyz"
output = "out/slow.gpkg"
timeout = 1

[[survey]]
name = "harbour"
soundings = "{HARBOUR}:soundings"
output = "out/harbour.gpkg"
report = "out/harbour.json"
"""
    )
    proc = batch(job / "night.toml", cwd=elsewhere)
    os.kill(worker_reading(job / "crash.xyz"), signal.SIGKILL)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 1, err
    results = json.loads((job / "night.results.json").read_text())
    assert results["exit_code"] == 1 and results["failed"] == 2
    by_name = {r["name"]: r for r in results["surveys"]}
    assert [r["name"] for r in results["surveys"]] == ["crasher", "sleeper", "harbour"]
    assert by_name["crasher"]["status"] == "crashed"
    assert by_name["crasher"]["signal"] == "SIGKILL"
    assert by_name["sleeper"]["status"] == "timeout"
    assert "timed out after 1 s" in by_name["sleeper"]["error"]
    assert by_name["harbour"]["status"] == "ok" and by_name["harbour"]["soundings_read"] == 7164
    lines = err.splitlines()
    assert any("crasher: CRASHED: crashed (SIGKILL)" in ln for ln in lines), lines
    assert any("sleeper: TIMEOUT: timed out after 1 s" in ln for ln in lines), lines
    assert any(ln.startswith("tin-refine: harbour: ok") for ln in lines), lines
    # the per-survey report, relative to the job file
    assert json.loads((job / "out" / "harbour.json").read_text())["soundings_read"] == 7164
    assert sorted(p.name for p in (job / "out").iterdir()) == ["harbour.gpkg", "harbour.json"]
    assert leftovers(job) == [] and list(elsewhere.iterdir()) == []


def test_every_path_is_relative_to_the_job_file(dirs):
    pytest.importorskip("rasterio")
    pytest.importorskip("matplotlib")
    job, elsewhere = dirs
    (job / "harbour.gpkg").write_bytes(HARBOUR.read_bytes())
    (job / "j.toml").write_text(
        """
[[survey]]
name = "harbour"
soundings = "harbour.gpkg:soundings"
boundary = ["harbour.gpkg:boundary"]
output = ["out/h.gpkg", "out/h.xml"]
dem = "out/h.tif"
cell = 5
report = "out/h.json"
report_html = "out/h.html"
"""
    )
    proc = batch(job / "j.toml", "--results", "r.json", cwd=elsewhere)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    names = sorted(p.name for p in (job / "out").iterdir())
    assert names == ["h.gpkg", "h.html", "h.json", "h.tif", "h.xml"]
    assert json.loads((elsewhere / "r.json").read_text())["surveys"][0]["ok"]  # --results: cwd
    assert sorted(p.name for p in elsewhere.iterdir()) == ["r.json"]


def test_an_output_shared_by_two_surveys_stops_the_batch_before_it_starts(dirs):
    job, elsewhere = dirs
    (job / "j.toml").write_text(
        f"""
[[survey]]
name = "a"
soundings = "{HARBOUR}:soundings"
output = "out/same.gpkg"

[[survey]]
name = "b"
soundings = "{HARBOUR}:soundings"
output = "out/./same.gpkg"
"""
    )
    proc = batch(job / "j.toml", cwd=elsewhere)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 1
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and ": b: " in lines[0] and "given twice" in lines[0], lines
    assert list((job / "out").iterdir()) == [] and not (job / "j.results.json").exists()


def test_sigterm_stops_the_batch_and_its_workers(dirs):
    job, elsewhere = dirs
    os.mkfifo(job / "slow.xyz")
    (job / "j.toml").write_text(
        """
[defaults]
assume_crs = "EPSG:32618"

[[survey]]
name = "first"
soundings = "slow.xyz"
output = "out/first.gpkg"

[[survey]]
name = "second"
soundings = "slow.xyz"
output = "out/second.gpkg"
"""
    )
    proc = batch(job / "j.toml", cwd=elsewhere)
    worker = worker_reading(job / "slow.xyz")
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert err.strip().splitlines()[-1] == (
        "tin-refine: terminated (SIGTERM); temporary files removed"
    )
    with pytest.raises(ProcessLookupError):
        os.kill(worker, 0)
    results = json.loads((job / "j.results.json").read_text())
    assert [r["status"] for r in results["surveys"]] == ["interrupted", "not run"]
    assert list((job / "out").iterdir()) == [] and leftovers(job) == []
