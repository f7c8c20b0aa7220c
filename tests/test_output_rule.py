"""The output rule of :mod:`tin_refine.io.atomic`, piece by piece, with real files and
real processes: inputs caught by inode, exclusive locks that die with their holder, stale
temporaries of dead writers removed, no rename over a file that appeared meanwhile."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tin_refine.errors import OutputError
from tin_refine.io import atomic


def _dead_pid() -> int:
    """The PID of a process that has exited (and been reaped)."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_an_input_is_caught_through_a_hard_link_and_a_symlink(tmp_path: Path) -> None:
    survey = tmp_path / "survey.gpkg"
    survey.write_bytes(b"survey")
    os.link(survey, tmp_path / "linked.json")
    (tmp_path / "sym.json").symlink_to(survey)
    for name in ("linked.json", "sym.json", "./survey.gpkg"):
        with pytest.raises(OutputError, match="is an input"):
            atomic.check_output(tmp_path / name, [survey], overwrite=True)
    assert survey.read_bytes() == b"survey"


def test_checks_name_the_target(tmp_path: Path) -> None:
    with pytest.raises(OutputError, match=r"out\.json: directory .*missing does not exist"):
        atomic.check_output(tmp_path / "missing" / "out.json")
    (tmp_path / "d.json").mkdir()
    with pytest.raises(OutputError, match=r"d\.json: is a directory"):
        atomic.check_output(tmp_path / "d.json", overwrite=True)
    (tmp_path / "old.json").write_text("{}")
    with pytest.raises(OutputError, match=r"old\.json: exists \(use --overwrite"):
        atomic.check_output(tmp_path / "old.json")
    atomic.check_output(tmp_path / "old.json", overwrite=True)


def test_a_stale_temporary_of_a_dead_writer_is_removed_by_the_next_write(tmp_path: Path) -> None:
    target = tmp_path / "out.json"
    dead = _dead_pid()
    stale = tmp_path / f".out.json.{dead}.0123abcd.{atomic.TMP_TAG}.json"
    stale.write_text("half")
    journal = Path(f"{stale}-journal")  # what a driver made beside it
    journal.write_text("x")
    live = tmp_path / f".out.json.{os.getppid()}.0123abcd.{atomic.TMP_TAG}.json"
    live.write_text("someone else's, still running")
    other = tmp_path / f".other.json.{dead}.0123abcd.{atomic.TMP_TAG}.json"
    other.write_text("another target's")
    assert set(atomic.stale_temporaries(target)) == {stale, journal}
    with atomic.atomic_path(target) as tmp:
        tmp.write_text('{"ok": true}')
    assert json.loads(target.read_text()) == {"ok": True}
    assert not stale.exists() and not journal.exists()
    assert live.exists() and other.exists()


def test_the_lock_refuses_a_second_writer_and_dies_with_its_holder(tmp_path: Path) -> None:
    target = tmp_path / "out.json"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            (
                "import sys, time; from pathlib import Path; from tin_refine.io import atomic; "
                f"atomic._Lock.acquire(Path({str(target)!r})); print('held', flush=True); "
                "time.sleep(60)"
            ),
        ],
        stdout=subprocess.PIPE,
        text=True,
        # Not the clone's root: its source tin_refine (no compiled _core) would shadow the wheel.
        cwd=tmp_path,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        busy = rf"another tin-refine run \(process {holder.pid}\)"
        with pytest.raises(OutputError, match=busy), atomic.atomic_path(target) as tmp:
            tmp.write_text("{}")
        assert not target.exists()
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    lock = tmp_path / f".out.json{atomic.LOCK_SUFFIX}"
    assert lock.exists()  # SIGKILL left the file, but not the lock on it
    with atomic.atomic_path(target) as tmp:
        tmp.write_text("{}")
    assert target.exists() and not lock.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]


def test_no_rename_over_a_file_that_appeared_while_writing(tmp_path: Path) -> None:
    target = tmp_path / "out.json"
    appeared = "appeared while this run was writing it"
    with pytest.raises(OutputError, match=appeared), atomic.atomic_path(target) as tmp:
        tmp.write_text('{"mine": 1}')
        target.write_text('{"theirs": 1}')  # another program, not a tin-refine run
    assert json.loads(target.read_text()) == {"theirs": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]


def test_a_file_that_does_not_read_back_is_not_renamed(tmp_path: Path) -> None:
    for name, text in (("a.json", '{"cut": '), ("a.xml", "<?xml version='1.0'?>\n<LandXML>")):
        unreadable = rf"{name}: cannot write: the file written does not read back"
        with pytest.raises(OutputError, match=unreadable), atomic.atomic_path(tmp_path / name) as t:
            t.write_text(text)
    assert list(tmp_path.iterdir()) == []


def test_a_run_renames_only_at_its_commit_and_leaves_nothing_when_it_fails(
    tmp_path: Path,
) -> None:
    first, second = tmp_path / "first.json", tmp_path / "second.json"
    with pytest.raises(RuntimeError, match="later failure"), atomic.output_run() as run:
        run.reserve(first)
        run.reserve(second)
        with atomic.atomic_path(first) as tmp:
            tmp.write_text("{}")
        assert not first.exists()  # written and read back, not yet in place
        raise RuntimeError("later failure")
    assert list(tmp_path.iterdir()) == []
    with atomic.output_run() as run:
        run.reserve(first)
        with pytest.raises(OutputError, match="given twice"):
            run.reserve(tmp_path / "." / "first.json")
        with atomic.atomic_path(first) as tmp:
            tmp.write_text("{}")
        run.commit()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["first.json"]


def test_a_signal_inside_a_write_removes_the_temporary(tmp_path: Path) -> None:
    target = tmp_path / "out.json"
    with pytest.raises(KeyboardInterrupt), atomic.atomic_path(target) as tmp:
        tmp.write_text("{")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_lock_takeover_waits_for_nobody(tmp_path: Path) -> None:
    """A lock file left by a killed run is taken over at once, not after a timeout."""
    target = tmp_path / "out.json"
    lock = tmp_path / f".out.json{atomic.LOCK_SUFFIX}"
    lock.write_text(f"{_dead_pid()}\n")
    started = time.perf_counter()
    with atomic.atomic_path(target) as tmp:
        tmp.write_text("{}")
    assert time.perf_counter() - started < 5.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]
