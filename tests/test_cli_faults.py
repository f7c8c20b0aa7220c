"""Issue 14: nothing lost, nothing overwritten, under faults. The CLI against a full disk
(a 5 MB tmpfs, as root), report paths that are inputs, racing runs, domains that drop
soundings, checks that must come before the build, and the one-line messages."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pyogrio = pytest.importorskip("pyogrio")
shapely = pytest.importorskip("shapely")
pytest.importorskip("pyproj")

from tin_refine.cli import main
from tin_refine.io.atomic import LOCK_SUFFIX, TMP_TAG

ROOT = Path(__file__).resolve().parents[1]
HARBOUR = ROOT / "sample_surveys" / "synthetic_harbour" / "harbour.gpkg"
SOUNDINGS = f"{HARBOUR}:soundings"


def cli(*args: str, cwd: Path | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    """The real command in its own process."""
    return subprocess.run(
        [sys.executable, "-P", "-m", "tin_refine", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
        check=False,
    )


def error_line(stderr: str) -> str:
    """The command's stderr is exactly one line (with -q), the error."""
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    assert lines[0].startswith("tin-refine: error: "), lines
    assert "Traceback" not in stderr and "internal error" not in stderr
    return lines[0]


def ours(directory: Path) -> list[str]:
    """Temporaries and lock files of ours in ``directory``."""
    return sorted(p.name for p in directory.iterdir() if TMP_TAG in p.name or LOCK_SUFFIX in p.name)


def write_polygon(path: Path, ring: list[tuple[float, float]], layer: str = "boundary") -> None:
    pyogrio.raw.write(
        str(path),
        shapely.to_wkb(np.array([shapely.Polygon(ring)], dtype=object)),
        field_data=[],
        fields=[],
        layer=layer,
        driver="GPKG",
        geometry_type="Polygon",
        crs="EPSG:32618",
    )


# ------------------------------------------------------------------ 1. report paths


def test_report_never_overwrites_an_input_or_an_existing_file(tmp_path, capsys):
    victim = tmp_path / "victim.gpkg"
    victim.write_bytes(HARBOUR.read_bytes())
    before = victim.read_bytes()
    os.link(victim, tmp_path / "victim.json")  # the same file under a .json name
    cases = [
        (["--report", str(victim)], "victim.gpkg"),
        (["--report", str(tmp_path / "victim.json"), "--overwrite"], "is an input"),
    ]
    for extra, expected in cases:
        capsys.readouterr()
        assert main(["build", f"{victim}:soundings", "-o", str(tmp_path / "t.gpkg"), "-q",
                     *extra]) == 1  # fmt: skip
        line = capsys.readouterr().err.strip()
        assert expected in line and len(line.splitlines()) == 1, line
    assert victim.read_bytes() == before
    existing = tmp_path / "out.json"
    existing.write_text('{"keep": true}')
    capsys.readouterr()
    assert main(["build", SOUNDINGS, "-o", str(tmp_path / "t.gpkg"), "-q",
                 "--report", str(existing)]) == 1  # fmt: skip
    assert "exists (use --overwrite" in capsys.readouterr().err
    assert json.loads(existing.read_text()) == {"keep": True}
    assert not (tmp_path / "t.gpkg").exists()


# ------------------------------------------------------------------ 2. a full disk


@pytest.fixture(scope="module")
def small_disk(tmp_path_factory):
    """A 5 MB tmpfs: a disk that fills up (needs root to mount; CI runs as root)."""
    if os.geteuid() != 0:
        pytest.skip("a full disk is a 5 MB tmpfs, and mounting one needs root")
    mountpoint = tmp_path_factory.mktemp("small_disk")
    proc = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=5m", "tmpfs", str(mountpoint)],
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs: {proc.stderr.strip()}")
    try:
        yield mountpoint
    finally:
        subprocess.run(["umount", str(mountpoint)], check=False)


def _refill(disk: Path, full: bool) -> None:
    """Empties the disk; with ``full``, fills it to the last byte with one file."""
    for p in disk.iterdir():
        p.unlink()
    if not full:
        return
    fd = os.open(disk / "filler", os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    try:
        for size in (1 << 20, 1 << 12, 1):
            block = b"\0" * size
            while True:
                try:
                    if os.write(fd, block) == 0:
                        break
                except OSError:
                    break
    finally:
        os.close(fd)


@pytest.fixture(scope="module")
def built_tin(tmp_path_factory) -> Path:
    """The harbour TIN (MLLW, so that S-102 can be written from it)."""
    out = tmp_path_factory.mktemp("tin") / "harbour.gpkg"
    assert main(["build", SOUNDINGS, "-o", str(out), "--vertical-datum", "MLLW", "-q"]) == 0
    return out


# (arguments with {disk} for the full disk and {here} for a disk with room, the files the
# error may name). Rasters at 0.5 m are 17 MB: they fill even an empty 5 MB disk midway.
FULL_DISK_CASES = {
    "tin-gpkg": (["build", SOUNDINGS, "-o", "{disk}/t.gpkg"], ["t.gpkg"]),
    "tin-shp": (["build", SOUNDINGS, "-o", "{disk}/t.shp"], ["t_triangles.shp", "t_vertices.shp"]),
    "tin-landxml": (["build", SOUNDINGS, "-o", "{disk}/t.xml"], ["t.xml"]),
    "tin-2dm": (["build", SOUNDINGS, "-o", "{disk}/t.2dm"], ["t.2dm"]),
    "report-json": (["build", SOUNDINGS, "-o", "{here}/t.gpkg", "--report", "{disk}/r.json"],
                    ["r.json"]),
    "report-html": (["build", SOUNDINGS, "-o", "{here}/t.gpkg", "--report-html", "{disk}/r.html"],
                    ["r.html"]),
    "build-dem": (["build", SOUNDINGS, "-o", "{here}/t.gpkg", "--dem", "{disk}/d.tif", "--cell",
                   "0.5"], ["d.tif"]),
    "grid-tif": (["grid", "{tin}", "-o", "{disk}/g.tif", "--cell", "0.5"], ["g.tif"]),
    "grid-cog": (["grid", "{tin}", "-o", "{disk}/g.tif", "--format", "cog", "--cell", "0.5"],
                 ["g.tif"]),
    "grid-bag": (["grid", "{tin}", "-o", "{disk}/g.bag", "--cell", "0.5"], ["g.bag"]),
    "grid-s102": (["grid", "{tin}", "-o", "{disk}/g.h5", "--cell", "0.5"], ["g.h5", "MD_g.XML"]),
    "grid-netcdf": (["grid", "{tin}", "-o", "{disk}/g.nc", "--cell", "0.5"], ["g.nc", "g_std.nc"]),
    "contours": (["contours", "{tin}", "-o", "{disk}/c.gpkg", "--interval", "1"], ["c.gpkg"]),
    "triangulate": (["triangulate", "{npz}", "-o", "{disk}/t.npz"], ["t.npz"]),
}  # fmt: skip


# Every case on a disk filled to the last byte; the 17 MB rasters also on an empty disk,
# which they fill midway through the write.
FULL_DISK_RUNS = [(case, True) for case in sorted(FULL_DISK_CASES)] + [
    (case, False) for case in sorted(FULL_DISK_CASES) if case.startswith(("grid", "build-dem"))
]


@pytest.mark.parametrize(
    ("case", "full"),
    FULL_DISK_RUNS,
    ids=[f"{c}-{'filled' if f else 'empty'}" for c, f in FULL_DISK_RUNS],
)
def test_full_disk_is_one_line_exit_1_and_leaves_nothing(
    case, full, small_disk, built_tin, tmp_path
):
    template, names = FULL_DISK_CASES[case]
    pytest.importorskip("rasterio")
    pytest.importorskip("h5py")
    pytest.importorskip("matplotlib")
    _refill(small_disk, full)
    here = tmp_path / "here"
    here.mkdir()
    npz = tmp_path / "points.npz"
    np.savez(npz, points=np.random.default_rng(1).uniform(0, 100, (5000, 2)))
    values = {"disk": small_disk, "here": here, "tin": built_tin, "npz": npz}
    args = [a.format(**values) for a in template]
    proc = cli(*args, "-q")
    assert proc.returncode == 1, proc.stderr
    line = error_line(proc.stderr)
    assert any(f"{small_disk}/{name}: " in line for name in names), line
    assert "No space left on device" in line, line
    assert TMP_TAG not in line
    assert sorted(p.name for p in small_disk.iterdir()) == (["filler"] if full else [])
    assert list(here.iterdir()) == []  # the TIN written elsewhere is removed with the run


def test_a_failed_overwrite_keeps_the_old_outputs(small_disk, tmp_path):
    """Every output of a run is renamed into place only when all are written: a run with
    --overwrite that fails on its last output leaves the previous run's files as they were."""
    pytest.importorskip("matplotlib")
    _refill(small_disk, True)
    old = tmp_path / "t.gpkg"
    old.write_bytes(b"previous run")
    proc = cli("build", SOUNDINGS, "-o", old, "--report-html", small_disk / "r.html",
               "--overwrite", "-q")  # fmt: skip
    assert proc.returncode == 1
    assert "r.html: cannot write: No space left on device" in error_line(proc.stderr)
    assert old.read_bytes() == b"previous run"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.gpkg"]


# ------------------------------------------------------------------ 3. the domain


def test_a_boundary_that_keeps_no_sounding_is_an_error(tmp_path, capsys):
    far = tmp_path / "far.gpkg"
    x0, y0 = 370_000 + 140_000, 4_250_000
    write_polygon(far, [(x0, y0), (x0 + 500, y0), (x0 + 500, y0 + 500), (x0, y0 + 500)])
    out = tmp_path / "t.gpkg"
    assert main(["build", SOUNDINGS, "--boundary", str(far), "-o", str(out), "-q"]) == 1
    line = capsys.readouterr().err.strip()
    assert len(line.splitlines()) == 1
    assert str(far) in line and "keeps no sounding" in line, line
    assert "all 7152 soundings (of 7164 read, 12 merged)" in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["far.gpkg"]


def test_land_over_every_sounding_names_the_land_input(tmp_path, capsys):
    land = tmp_path / "land.gpkg"
    write_polygon(land, [(369_000, 4_249_000), (372_000, 4_249_000), (372_000, 4_252_000),
                         (369_000, 4_252_000)], layer="land")  # fmt: skip
    out = tmp_path / "t.gpkg"
    assert main(["build", SOUNDINGS, "--coastline", str(land), "-o", str(out), "-q"]) == 1
    line = capsys.readouterr().err.strip()
    assert str(land) in line and len(line.splitlines()) == 1, line
    assert not out.exists()


def test_soundings_dropped_by_a_boundary_are_said_on_stderr_and_in_the_report(tmp_path, capsys):
    bowtie = tmp_path / "bowtie.gpkg"
    # A self-crossing ring over the survey (370005..370897 x 4250024..4250792): the
    # even-odd rule keeps two triangles of it, and the soundings in between are dropped.
    write_polygon(bowtie, [(369_900, 4_249_900), (371_000, 4_250_900), (371_000, 4_249_900),
                           (369_900, 4_250_900)])  # fmt: skip
    out, report = tmp_path / "t.gpkg", tmp_path / "r.json"
    argv = ["build", SOUNDINGS, "--boundary", str(bowtie), "-o", str(out), "--report", str(report)]
    assert main(argv) == 0
    err = capsys.readouterr().err
    rep = json.loads(report.read_text())
    dropped = rep["soundings_outside_domain"]
    assert 0 < dropped < 7152
    assert rep["soundings_removed_outside_boundary"] == dropped
    warnings = [ln for ln in err.splitlines() if ln.startswith("tin-refine: warning: ")]
    assert len(warnings) == 1, err
    assert (
        f"{dropped} of 7152 soundings (of 7164 read, 12 merged) are outside the domain"
        in (warnings[0])
    )
    assert str(bowtie) in warnings[0]
    assert any(f"{dropped} of 7152 soundings" in n for n in rep["notes"])
    # the counts are right: every dropped sounding is outside the kept triangles
    assert pyogrio.read_info(str(out), layer="vertices")["features"] == rep["vertices"]
    out.unlink()
    report.unlink()
    assert main([*argv, "-q"]) == 0
    assert capsys.readouterr().err == ""  # -q: the count is in the report only


def test_land_drops_are_counted_apart(tmp_path):
    h = str(HARBOUR)
    report = tmp_path / "r.json"
    argv = ["build", SOUNDINGS, "--coastline", f"{h}:coastline", "--coastline", f"{h}:land",
            "--boundary", f"{h}:boundary", "-o", str(tmp_path / "t.gpkg"), "--report", str(report),
            "-q"]  # fmt: skip
    assert main(argv) == 0
    rep = json.loads(report.read_text())
    parts = sum(rep[k] for k in ("soundings_removed_land", "soundings_removed_outside_boundary",
                                 "soundings_removed_max_edge"))  # fmt: skip
    assert parts == rep["soundings_outside_domain"]


# ------------------------------------------------------------------ 4. checks before the build


def test_every_output_is_checked_before_anything_is_written(tmp_path, capsys):
    good = tmp_path / "good.gpkg"
    cases = [
        (["-o", str(good), "-o", str(tmp_path / "a.foo")], "a.foo"),
        (["-o", str(good), "--dem", str(tmp_path / "x.tif"), "--cell", "0.0001"], "too large"),
        (["-o", str(good), "--dem", str(tmp_path / "x.h5"), "--cell", "5"], "vertical datum"),
        (["-o", str(good), "--report", str(tmp_path / "no" / "r.json")], "does not exist"),
        (["-o", str(good), "--report-html", str(tmp_path / "r.pdf")], "r.pdf"),
        (["-o", str(good), "-o", str(tmp_path / "." / "good.gpkg")], "given twice"),
    ]
    for extra, expected in cases:
        capsys.readouterr()
        assert main(["build", SOUNDINGS, "-q", *extra]) == 1, extra
        line = capsys.readouterr().err.strip()
        assert expected in line and len(line.splitlines()) == 1, (extra, line)
        assert list(tmp_path.iterdir()) == [], (extra, list(tmp_path.iterdir()))


def test_a_failure_after_the_tin_is_written_removes_it(tmp_path, capsys, monkeypatch):
    pytest.importorskip("matplotlib")
    from tin_refine.products import report as report_module

    def broken(*args, **kwargs):
        raise RuntimeError("matplotlib gave up")

    monkeypatch.setattr(report_module, "report_html", broken)
    out = tmp_path / "t.gpkg"
    argv = [
        "build",
        SOUNDINGS,
        "-o",
        str(out),
        "-o",
        str(tmp_path / "t.xml"),
        "--report-html",
        str(tmp_path / "r.html"),
        "--report",
        str(tmp_path / "r.json"),
        "-q",
    ]
    assert main(argv) == 1  # fmt: skip
    assert "matplotlib gave up" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ 6. racing writers


def test_racing_runs_cannot_all_create_one_output(tmp_path):
    out = tmp_path / "same.gpkg"
    cmd = [sys.executable, "-P", "-m", "tin_refine", "build", SOUNDINGS, "-o", str(out), "-q"]
    procs = [subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True) for _ in range(4)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]  # type: ignore[union-attr]
    codes = sorted(rc for rc, _ in results)
    assert codes == [0, 1, 1, 1], results
    for rc, err in results:
        if rc:
            line = error_line(err)
            assert "another tin-refine run" in line or "exists" in line, line
    assert pyogrio.read_info(str(out), layer="triangles")["features"] > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["same.gpkg"]


# ------------------------------------------------------------------ 8. messages


def test_header_only_xyz_and_huge_coordinates_give_one_line_no_warning(tmp_path):
    header = tmp_path / "h.xyz"
    header.write_text("x,y,depth\n")
    proc = cli("build", header, "--assume-crs", "EPSG:32618", "-o", tmp_path / "o.gpkg", "-q")
    assert proc.returncode == 1
    assert "h.xyz: no soundings (only a header)" in error_line(proc.stderr)
    huge = tmp_path / "huge.xyz"
    huge.write_text("x y depth\n1e300 1e300 5\n2e300 1 5\n3 1e300 4\n5 5 5\n")
    proc = cli("build", huge, "--assume-crs", "EPSG:32618", "-o", tmp_path / "o.gpkg", "-q")
    assert proc.returncode == 1
    line = error_line(proc.stderr)
    assert "huge.xyz" in line and "1e300" in line, line
    assert "Warning" not in proc.stderr


def test_a_missing_dbf_is_named(tmp_path, capsys):
    meta, _, wkb, fields = pyogrio.raw.read(str(HARBOUR), layer="soundings")
    shp = tmp_path / "s.shp"
    pyogrio.raw.write(str(shp), wkb, fields, meta["fields"], driver="ESRI Shapefile",
                      geometry_type="Point", crs=meta["crs"])  # fmt: skip
    (tmp_path / "s.dbf").unlink()
    assert main(["build", str(shp), "-o", str(tmp_path / "o.gpkg"), "-q"]) == 1
    line = capsys.readouterr().err.strip()
    assert str(tmp_path / "s.dbf") in line and "missing" in line, line


def test_triangulate_refuses_a_text_file_in_one_line(tmp_path, capsys):
    text = tmp_path / "points.npz"
    text.write_text("0 0\n1 0\n0 1\n")
    assert main(["triangulate", str(text), "-o", str(tmp_path / "o.npz")]) == 1
    line = capsys.readouterr().err.strip()
    assert line == f"tin-refine: error: {text}: not an .npz file (numpy.savez writes one)"


def test_a_read_only_directory_names_the_target(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    if os.geteuid() == 0:  # root writes through file modes: a read-only mount it is
        proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs", str(ro)],
                              capture_output=True, text=True, check=False)  # fmt: skip
        if proc.returncode != 0:
            pytest.skip(f"cannot mount a read-only tmpfs: {proc.stderr.strip()}")
    else:
        ro.chmod(0o555)
    try:
        target = ro / "t.gpkg"
        proc = cli("build", SOUNDINGS, "-o", target, "-q")
        assert proc.returncode == 1
        line = error_line(proc.stderr)
        assert line.startswith(f"tin-refine: error: {target}: cannot write in {ro}"), line
        assert TMP_TAG not in line
    finally:
        if os.geteuid() == 0:
            subprocess.run(["umount", str(ro)], check=False)
        else:
            ro.chmod(0o755)


@pytest.mark.parametrize(
    ("module", "args"),
    [
        ("rasterio", ["grid", "{tin}", "-o", "{out}/g.tif", "--cell", "5"]),
        ("h5py", ["grid", "{tin}", "-o", "{out}/g.h5", "--cell", "5"]),
        ("pyogrio", ["contours", "{tin}", "-o", "{out}/c.gpkg", "--interval", "2"]),
    ],
)
def test_a_missing_optional_module_says_which_extra_to_install(module, args, built_tin, tmp_path):
    argv = [a.format(tin=built_tin, out=tmp_path) for a in args]
    code = (
        f"import sys; sys.modules[{module!r}] = None\n"
        "from tin_refine.cli import main\n"
        f"sys.exit(main({argv!r}))"
    )
    proc = subprocess.run([sys.executable, "-P", "-c", code], capture_output=True, text=True,
                          check=False, timeout=300)  # fmt: skip
    assert proc.returncode == 1, proc.stderr
    line = error_line(proc.stderr)
    assert f"'{module}'" in line and 'pip install "tin-refine[io]"' in line, line
    assert list(tmp_path.iterdir()) == []
