"""The engine on real chart data nobody on this team wrote: NOAA ENC cell US4MD81M
(Chesapeake Bay) — 3 326 soundings, 60 467 coastline vertices with segments down to 9 mm
and corners down to 6°, 49 783 depth-contour vertices, dredged-area outlines.

Uses the bundled Cove Point cut (always there) and the full cell from ``../shared`` when it
sits beside the clone (as on CI) and the I/O extras (pyogrio, pyproj) are installed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import tin_refine

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_surveys" / "noaa_us4md81m" / "cove_point.npz"
CELL = ROOT.parent / "shared" / "data" / "real" / "noaa-enc-us4md81m" / "US4MD81M.000"


def _full_cell() -> tuple[np.ndarray, np.ndarray]:
    pytest.importorskip("pyogrio")
    pyproj = pytest.importorskip("pyproj")
    if not CELL.exists():
        pytest.skip(f"{CELL} not present")
    from tin_refine.io import s57

    to_utm = pyproj.Transformer.from_crs(4326, 32618, always_xy=True)
    soundings = s57.read_soundings(str(CELL))
    points = [np.column_stack(to_utm.transform(soundings[:, 0], soundings[:, 1]))]
    segments, offset = [], len(soundings)
    for layer, field in (("COALNE", None), ("DEPCNT", "VALDCO"), ("DRGARE", "DRVAL1")):
        lines = s57.read_lines(str(CELL), layer, field)
        points.append(np.column_stack(to_utm.transform(lines.vertices[:, 0], lines.vertices[:, 1])))
        for start, stop in zip(lines.parts[:-1], lines.parts[1:]):
            ids = np.arange(start, stop) + offset
            segments.append(np.column_stack([ids[:-1], ids[1:]]))
        offset += len(lines.vertices)
    return np.concatenate(points), np.concatenate(segments)


@pytest.mark.parametrize("method", ["etcm", "bisect"])
def test_cove_point_sample_conforms(method: str) -> None:
    data = np.load(SAMPLE)
    points, segments = data["points"], data["segments"]
    tin = tin_refine.conforming_delaunay(points, segments, method=method)
    report = tin_refine.validate(tin, points, segments)
    assert report.is_valid, report.problems
    assert np.array_equal(tin.vertices[: len(points)], points)
    # Shared line ends are exact duplicates in the chart; they are merged and counted.
    assert tin.stats["duplicates_merged"] == len(points) - len(np.unique(points, axis=0))


def test_full_chart_cell_conforms_with_few_steiner_points() -> None:
    points, segments = _full_cell()
    assert len(points) == 3326 + 60467 + 49783 + 115
    etcm = tin_refine.conforming_delaunay(points, segments, method="etcm")
    report = tin_refine.validate(etcm, points, segments)
    assert report.is_valid, report.problems
    bisect = tin_refine.conforming_delaunay(points, segments, method="bisect")
    assert tin_refine.validate(bisect, points, segments).is_valid
    # Measured: 730 against 803 (Triangle -pcDQ adds 5 462 on the same lines).
    assert etcm.n_steiner < bisect.n_steiner
    assert etcm.n_steiner < 0.01 * len(points)


def test_full_chart_cell_is_stable_under_swaps_and_shuffles() -> None:
    points, segments = _full_cell()
    base = tin_refine.conforming_delaunay(points, segments)
    order = np.random.default_rng(7).permutation(len(segments))
    other = tin_refine.conforming_delaunay(points, segments[order][:, ::-1].copy())
    assert base.vertices.tobytes() == other.vertices.tobytes()
    assert base.triangles.tobytes() == other.triangles.tobytes()
