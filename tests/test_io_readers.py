"""Survey readers (GPKG, Shapefile, S-57, XYZ/CSV) and the working-CRS step.

Files are written in the test with pyogrio's raw writer (no geopandas); the real NOAA cell
is used when it is found beside the clone (``../shared/data/real``) or through
``TIN_REFINE_REAL_DATA`` (the ``data/real`` folder, the cell's folder or the ``.000``).
"""

from __future__ import annotations

import os
import struct
from pathlib import Path

import numpy as np
import pytest

pyogrio = pytest.importorskip("pyogrio")
shapely = pytest.importorskip("shapely")
pyproj = pytest.importorskip("pyproj")

from tin_refine.errors import SurveyError
from tin_refine.io import crs as crs_io
from tin_refine.io import layers, s57, vector, xyz
from tin_refine.survey import Lines, Points

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True, params=["arrow", "features"])
def read_path(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """Every reader test runs through both of GDAL's interfaces: Arrow (columnar, used
    when pyarrow is installed) and feature by feature (the fallback)."""
    if request.param == "arrow":
        pytest.importorskip("pyarrow")
    monkeypatch.setattr(vector, "USE_ARROW", request.param == "arrow")
    return request.param


SAMPLE_GPKG = ROOT / "sample_surveys" / "noaa_us4md81m" / "cove_point.gpkg"
CELL_NAME = "US4MD81M.000"


def _real_cell() -> Path:
    candidates = []
    env = os.environ.get("TIN_REFINE_REAL_DATA")
    if env:
        base = Path(env)
        candidates += [base, base / CELL_NAME, base / "noaa-enc-us4md81m" / CELL_NAME]
    candidates.append(ROOT.parent / "shared" / "data" / "real" / "noaa-enc-us4md81m" / CELL_NAME)
    for candidate in candidates:
        if candidate.is_file() and candidate.name == CELL_NAME:
            return candidate
    pytest.skip("NOAA cell US4MD81M not found (../shared/data/real or TIN_REFINE_REAL_DATA)")


def write_layer(
    path: Path,
    layer: str,
    wkt: list[str],
    fields: dict[str, np.ndarray] | None = None,
    *,
    geometry_type: str,
    crs: str | None = "EPSG:32618",
    driver: str = "GPKG",
    wkb: list[bytes] | None = None,
) -> None:
    """One layer written with GDAL through pyogrio (appending to an existing GeoPackage)."""
    fields = fields or {}
    geometry = np.asarray(
        wkb if wkb is not None else shapely.to_wkb(shapely.from_wkt(wkt)), dtype=object
    )
    pyogrio.raw.write(
        str(path),
        geometry,
        [np.asarray(v) for v in fields.values()],
        list(fields),
        layer=layer,
        driver=driver,
        geometry_type=geometry_type,
        crs=crs,
        append=path.exists() and driver == "GPKG",
    )


def one_line(exc: pytest.ExceptionInfo) -> str:
    message = str(exc.value)
    assert "\n" not in message
    return message


# --- specs --------------------------------------------------------------------------------


def test_parse_spec(tmp_path: Path) -> None:
    gpkg = tmp_path / "a.gpkg"
    gpkg.write_bytes(b"")
    assert layers.parse_spec(str(gpkg)) == (gpkg, None)
    assert layers.parse_spec(f"{gpkg}:lines") == (gpkg, "lines")
    odd = tmp_path / "b.gpkg:x"  # a plain existing path wins over the split
    odd.write_bytes(b"")
    assert layers.parse_spec(str(odd)) == (odd, None)
    missing = tmp_path / "c.gpkg:lines"
    assert layers.parse_spec(str(missing)) == (missing, None)


@pytest.mark.parametrize(
    ("name", "depth"),
    [
        ("depth", True),
        ("DEPTH_M", True),
        ("dpt", True),
        ("VALSOU", True),
        ("VALDCO", True),
        ("DRVAL1", True),
        ("sounding", True),
        ("z", False),
        ("elevation", False),
        ("id", False),
    ],
)
def test_depth_names(name: str, depth: bool) -> None:
    assert layers.is_depth_name(name) is depth


# --- vector points ------------------------------------------------------------------------


def test_gpkg_points_depth_field_default_down(tmp_path: Path) -> None:
    path = tmp_path / "s.gpkg"
    write_layer(
        path,
        "soundings",
        ["POINT (500000 4250000)", "POINT (500010 4250005)"],
        {"depth": np.array([3.5, 12.0]), "id": np.array([7, 8])},
        geometry_type="Point",
    )
    points = vector.read_points(f"{path}:soundings", vertical_datum="MLLW")
    assert isinstance(points, Points)
    np.testing.assert_array_equal(points.xy, [[500000, 4250000], [500010, 4250005]])
    np.testing.assert_array_equal(points.z, [-3.5, -12.0])  # depth down → elevation up
    np.testing.assert_array_equal(points.fid, [1, 2])
    assert points.source == f"{path}:soundings"
    assert points.crs == "EPSG:32618" and points.vertical_datum == "MLLW"
    # An explicit sign wins over the name.
    assert vector.read_points(path, z_positive="up").z.tolist() == [3.5, 12.0]


def test_gpkg_point_z_needs_a_sign(tmp_path: Path) -> None:
    path = tmp_path / "z.gpkg"
    write_layer(path, "pts", ["POINT Z (1 2 -4.5)", "POINT Z (3 4 -6)"], geometry_type="Point Z")
    with pytest.raises(SurveyError, match="--z-positive") as exc:
        vector.read_points(path)
    assert str(path) in one_line(exc)
    assert vector.read_points(path, z_positive="up").z.tolist() == [-4.5, -6.0]
    assert vector.read_points(path, z_positive="down").z.tolist() == [4.5, 6.0]


def test_multipoints_are_split_keeping_their_feature(tmp_path: Path) -> None:
    path = tmp_path / "m.gpkg"
    write_layer(
        path,
        "mp",
        ["MULTIPOINT Z ((0 0 1), (1 0 2), (2 0 3))", "MULTIPOINT Z ((5 5 9))"],
        geometry_type="MultiPoint Z",
    )
    points = vector.read_points(path, z_positive="down")
    assert len(points) == 4
    np.testing.assert_array_equal(points.fid, [1, 1, 1, 2])
    np.testing.assert_array_equal(points.z, [-1, -2, -3, -9])


def test_named_z_field(tmp_path: Path) -> None:
    path = tmp_path / "f.gpkg"
    write_layer(
        path,
        "pts",
        ["POINT (0 0)", "POINT (1 1)"],
        {"elev": np.array([-2.0, -3.0]), "depth": np.array([2.0, 3.0])},
        geometry_type="Point",
    )
    with pytest.raises(SurveyError, match="'elev' has no stated sign"):
        vector.read_points(path, z_field="elev")
    assert vector.read_points(path, z_field="ELEV", z_positive="up").z.tolist() == [-2.0, -3.0]
    with pytest.raises(SurveyError) as exc:
        vector.read_points(path, z_field="height")
    message = one_line(exc)
    assert str(path) in message and "'height'" in message and "elev, depth" in message


def test_shapefile_points_and_3d_lines(tmp_path: Path) -> None:
    shp = tmp_path / "soundings.shp"
    write_layer(
        shp,
        "soundings",
        ["POINT (10 20)", "POINT (11 21)", "POINT (12 22)"],
        {"DEPTH": np.array([1.0, 2.0, 3.0])},
        geometry_type="Point",
        driver="ESRI Shapefile",
    )
    points = vector.read_points(shp)
    assert points.z.tolist() == [-1.0, -2.0, -3.0]
    assert points.crs == "EPSG:32618"
    np.testing.assert_array_equal(points.fid, [0, 1, 2])  # shapefile FIDs start at 0
    lines_path = tmp_path / "breaklines.shp"
    write_layer(
        lines_path,
        "breaklines",
        ["LINESTRING Z (0 0 -1, 10 0 -2, 20 0 -3)"],
        geometry_type="LineString Z",
        driver="ESRI Shapefile",
    )
    lines = vector.read_lines(lines_path, "breakline", z_positive="up")
    assert lines.z.tolist() == [-1.0, -2.0, -3.0]
    assert lines.parts.tolist() == [0, 3]


# --- vector lines -------------------------------------------------------------------------


def test_lines_2d_3d_multi_and_parts(tmp_path: Path) -> None:
    path = tmp_path / "l.gpkg"
    write_layer(
        path,
        "edges",
        ["LINESTRING (0 0, 1 0, 2 0)", "MULTILINESTRING ((0 5, 1 5), (0 6, 1 6, 2 6))"],
        geometry_type="MultiLineString",
    )
    lines = vector.read_lines(path, "breakline")
    assert isinstance(lines, Lines) and lines.kind == "breakline"
    assert lines.parts.tolist() == [0, 3, 5, 8]
    assert lines.fid.tolist() == [1, 2, 2]
    assert np.isnan(lines.z).all()  # 2-D breakline: Z from the surface, no sign needed
    np.testing.assert_array_equal(lines.part(2), [[0, 6], [1, 6], [2, 6]])


def test_contour_takes_its_depth_field(tmp_path: Path) -> None:
    path = tmp_path / "c.gpkg"
    write_layer(
        path,
        "contours",
        ["LINESTRING (0 0, 1 1)", "LINESTRING (0 1, 1 2, 2 3)"],
        {"valdco": np.array([5.4, 9.1])},
        geometry_type="LineString",
    )
    lines = vector.read_lines(path, "contour")
    assert lines.z.tolist() == [-5.4, -5.4, -9.1, -9.1, -9.1]
    flat = tmp_path / "c2.gpkg"
    write_layer(flat, "c", ["LINESTRING (0 0, 1 1)"], geometry_type="LineString")
    with pytest.raises(SurveyError, match="contour has no Z"):
        vector.read_lines(flat, "contour")


def test_polygons_give_rings_for_land_and_boundary(tmp_path: Path) -> None:
    path = tmp_path / "land.gpkg"
    write_layer(
        path,
        "land",
        [
            "POLYGON ((0 0, 10 0, 10 10, 0 10, 0 0), (2 2, 3 2, 3 3, 2 2))",
            "MULTIPOLYGON (((20 0, 21 0, 21 1, 20 0)), ((30 0, 31 0, 31 1, 30 0)))",
        ],
        geometry_type="MultiPolygon",
    )
    for kind in ("land", "boundary", "coastline", "breakline"):
        lines = vector.read_lines(path, kind)
        assert lines.parts.tolist() == [0, 5, 9, 13, 17]
        assert lines.fid.tolist() == [1, 1, 2, 2]
        for p in range(lines.n_parts):  # a ring repeats its first vertex
            np.testing.assert_array_equal(lines.part(p)[0], lines.part(p)[-1])
    open_line = tmp_path / "open.gpkg"
    write_layer(
        open_line,
        "l",
        ["LINESTRING (0 0, 1 0, 1 1, 0 0)", "LINESTRING (5 5, 6 6)"],
        geometry_type="LineString",
    )
    assert vector.read_lines(open_line, "coastline").n_parts == 2
    with pytest.raises(SurveyError, match="feature 2: land needs polygons or closed lines"):
        vector.read_lines(open_line, "land")


# --- bad inputs: one line naming file, layer and feature -------------------------------------


def test_missing_file(tmp_path: Path) -> None:
    missing = tmp_path / "nope.gpkg"
    with pytest.raises(SurveyError, match="no such file") as exc:
        vector.read_points(missing)
    assert str(missing) in one_line(exc)
    with pytest.raises(SurveyError, match="no such file"):
        vector.read_lines(f"{missing}:lines", "breakline")
    with pytest.raises(SurveyError, match="no such file"):
        xyz.read_xyz(tmp_path / "nope.xyz", z_positive="down")


def test_unreadable_file_and_unknown_layer(tmp_path: Path) -> None:
    junk = tmp_path / "junk.gpkg"
    junk.write_text("not a geopackage")
    with pytest.raises(SurveyError, match="cannot open") as exc:
        vector.read_points(junk)
    assert str(junk) in one_line(exc)
    path = tmp_path / "two.gpkg"
    write_layer(path, "a", ["POINT (0 0)"], {"depth": np.array([1.0])}, geometry_type="Point")
    write_layer(path, "b", ["POINT (0 0)"], {"depth": np.array([1.0])}, geometry_type="Point")
    with pytest.raises(SurveyError, match=r"no layer 'c' \(layers: a, b\)"):
        vector.read_points(f"{path}:c")
    with pytest.raises(SurveyError, match="has 2 layers .*FILE:LAYER"):
        vector.read_points(path)


def test_wrong_geometry_type(tmp_path: Path) -> None:
    path = tmp_path / "w.gpkg"
    write_layer(
        path,
        "lines",
        ["LINESTRING (0 0, 1 1)", "LINESTRING (2 2, 3 3)"],
        {"depth": np.array([1.0, 2.0])},
        geometry_type="LineString",
    )
    write_layer(path, "points", ["POINT (0 0)"], {"depth": np.array([1.0])}, geometry_type="Point")
    with pytest.raises(SurveyError) as exc:
        vector.read_points(f"{path}:lines")
    message = one_line(exc)
    assert f"{path}:lines: feature 1: geometry is LineString; soundings need points" == message
    with pytest.raises(SurveyError, match=r":points: feature 1: geometry is Point"):
        vector.read_lines(f"{path}:points", "breakline")


def test_empty_layer(tmp_path: Path) -> None:
    path = tmp_path / "e.gpkg"
    write_layer(path, "nothing", [], {"depth": np.array([], dtype=float)}, geometry_type="Point")
    with pytest.raises(SurveyError) as exc:
        vector.read_points(path)
    assert one_line(exc) == f"{path}:nothing: layer is empty"


def test_nan_z_names_the_feature(tmp_path: Path) -> None:
    path = tmp_path / "n.gpkg"
    write_layer(
        path,
        "s",
        ["POINT (0 0)", "POINT (1 0)", "POINT (2 0)"],
        {"depth": np.array([1.0, np.nan, 2.0])},
        geometry_type="Point",
    )
    with pytest.raises(SurveyError) as exc:
        vector.read_points(f"{path}:s")
    assert one_line(exc).startswith(f"{path}:s: feature 2: Z is NaN")


def test_breakline_with_one_vertex_names_the_feature(tmp_path: Path) -> None:
    path = tmp_path / "one.gpkg"
    good = shapely.to_wkb(shapely.from_wkt("LINESTRING (0 0, 1 1)"))
    single = struct.pack("<BII2d", 1, 2, 1, 5.0, 5.0)  # LineString with one vertex
    write_layer(path, "bl", [], geometry_type="LineString", wkb=[good, good, single])
    with pytest.raises(SurveyError) as exc:
        vector.read_lines(f"{path}:bl", "breakline")
    assert one_line(exc) == f"{path}:bl: feature 3: breakline has fewer than two vertices"
    empty = tmp_path / "empty_line.gpkg"
    write_layer(
        empty, "bl", ["LINESTRING (0 0, 1 1)", "LINESTRING EMPTY"], geometry_type="LineString"
    )
    with pytest.raises(SurveyError, match="feature 2: coastline has fewer than two vertices"):
        vector.read_lines(empty, "coastline")


def test_points_without_z(tmp_path: Path) -> None:
    path = tmp_path / "flat.gpkg"
    write_layer(
        path, "p", ["POINT (0 0)"], {"name": np.array(["a"], dtype=object)}, geometry_type="Point"
    )
    with pytest.raises(SurveyError, match=r"points have no Z; .*\(fields: name\)"):
        vector.read_points(path, z_positive="down")


# --- XYZ / CSV ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "z_positive", "xy", "z"),
    [
        ("x,y,z\n1,2,3\n4,5,6\n", "up", [[1, 2], [4, 5]], [3, 6]),
        ("easting;northing;depth\n1,5;2,25;3,5\n4;5;6\n", None, [[1.5, 2.25], [4, 5]], [-3.5, -6]),
        (
            "lon\tlat\tdepth_m\n-76.4\t38.5\t4.2\n-76.5\t38.6\t5\n",
            None,
            [[-76.4, 38.5], [-76.5, 38.6]],
            [-4.2, -5],
        ),
        ("# exported\n  1 2 3\n\n4   5 6  \n", "down", [[1, 2], [4, 5]], [-3, -6]),
        (
            '"X", "Y", "Sounding", "quality"\n1, 2, 3, 9\n4, 5, 6, 9\n',
            None,
            [[1, 2], [4, 5]],
            [-3, -6],
        ),
    ],
    ids=[
        "comma-header-z",
        "semicolon-decimal-comma",
        "tab-lonlat",
        "whitespace-headerless",
        "quoted-extra-column",
    ],
)
def test_xyz_variants(tmp_path: Path, text: str, z_positive: str | None, xy, z) -> None:
    path = tmp_path / "s.xyz"
    path.write_text(text)
    points = vector.read_points(path, z_positive=z_positive, assume_crs="EPSG:32618")
    np.testing.assert_allclose(points.xy, xy)
    np.testing.assert_allclose(points.z, z)
    assert points.crs == "EPSG:32618" and points.source == str(path)


def test_xyz_line_numbers_and_errors(tmp_path: Path) -> None:
    path = tmp_path / "s.csv"
    path.write_text("x,y,depth\n1,2,3\n# note\n4,5,6\n7,8,nan\n")
    with pytest.raises(SurveyError) as exc:
        xyz.read_xyz(path)
    assert one_line(exc) == f"{path}: line 5: Z is NaN"
    path.write_text("x,y,depth\n1,2,3\n4,5\n")
    with pytest.raises(SurveyError, match=r"line 3: expected 3 columns, got 2"):
        xyz.read_xyz(path)
    path.write_text("x,y,depth\n1,2,3\n4,5,deep\n")
    with pytest.raises(SurveyError, match=r"line 3: not a number: 'deep'"):
        xyz.read_xyz(path)
    path.write_text("1 2 3\n")
    with pytest.raises(SurveyError, match="third column .* --z-positive"):
        xyz.read_xyz(path)
    path.write_text("a,b,c\n1,2,3\n")
    with pytest.raises(SurveyError, match=r"no x/y columns .*\(columns: a, b, c\)"):
        xyz.read_xyz(path)
    path.write_text("x,y,z,d2\n1,2,3,4\n")
    with pytest.raises(SurveyError, match=r"no column 'q' \(columns: x, y, z, d2\)"):
        xyz.read_xyz(path, z_field="q")
    assert xyz.read_xyz(path, z_field="4", z_positive="up").z.tolist() == [4.0]
    path.write_text("x,y,depth\n1,2,3\n\n4,5,6\n")
    assert xyz.read_xyz(path).fid.tolist() == [2, 4]


def test_xyz_crs_from_prj(tmp_path: Path) -> None:
    path = tmp_path / "s.xyz"
    path.write_text("x y depth\n500000 4250000 3\n")
    assert xyz.read_xyz(path).crs is None
    path.with_suffix(".prj").write_text(pyproj.CRS("EPSG:26918").to_wkt("WKT1_ESRI"))
    assert xyz.read_xyz(path, assume_crs="EPSG:32618").crs == "EPSG:26918"  # the file wins
    info = layers.describe(path)
    assert info[0]["crs"] == "EPSG:26918" and info[0]["features"] == 1
    assert info[0]["z_range"] == {"source": "depth", "min": 3.0, "max": 3.0, "z_positive": "down"}


# --- describe -----------------------------------------------------------------------------


def test_describe_gpkg(tmp_path: Path) -> None:
    path = tmp_path / "d.gpkg"
    write_layer(
        path,
        "soundings",
        ["POINT (0 0)", "POINT (1 1)"],
        {"depth": np.array([2.0, 7.5])},
        geometry_type="Point",
        crs="EPSG:4326",
    )
    write_layer(path, "lines", ["LINESTRING Z (0 0 -1, 1 1 -4)"], geometry_type="LineString Z")
    info = {d["name"]: d for d in layers.describe(path)}
    assert info["soundings"]["geometry_type"] == "Point"
    assert info["soundings"]["crs"] == "EPSG:4326"
    assert info["soundings"]["features"] == 2 and info["soundings"]["fields"] == ["depth"]
    assert info["soundings"]["z_range"] == {
        "source": "depth",
        "min": 2.0,
        "max": 7.5,
        "z_positive": "down",
    }
    assert info["lines"]["geometry_type"] == "LineString Z"
    assert info["lines"]["z_range"] == {
        "source": "geometry",
        "min": -4.0,
        "max": -1.0,
        "z_positive": None,
    }


def test_describe_bundled_sample() -> None:
    info = {d["name"]: d for d in layers.describe(SAMPLE_GPKG)}
    assert set(info) == {"soundings", "coastline", "contours", "channels", "land"}
    assert {d["crs"] for d in info.values()} == {"EPSG:4326"}
    assert info["soundings"]["features"] == 610
    assert info["contours"]["z_range"]["source"] == "valdco"
    assert info["channels"]["geometry_type"] == "Polygon"


# --- CRS ----------------------------------------------------------------------------------


def test_bundled_sample_goes_to_utm_18n() -> None:
    soundings = vector.read_points(f"{SAMPLE_GPKG}:soundings")
    assert soundings.crs == "EPSG:4326" and soundings.vertical_datum == "MLLW"
    assert (soundings.z < 0).all()  # depths below MLLW: elevations negative
    lines = [
        vector.read_lines(f"{SAMPLE_GPKG}:coastline", "coastline"),
        vector.read_lines(f"{SAMPLE_GPKG}:contours", "contour"),
        vector.read_lines(f"{SAMPLE_GPKG}:channels", "breakline"),
        vector.read_lines(f"{SAMPLE_GPKG}:land", "land"),
    ]
    survey = crs_io.to_working_crs([soundings], lines)
    assert survey.crs == "EPSG:32618"
    assert survey.vertical_datum == "MLLW"
    assert any("UTM zone 18N" in note for note in survey.notes)
    assert {line.crs for line in survey.lines} == {"EPSG:32618"}
    to_utm = pyproj.Transformer.from_crs(4326, 32618, always_xy=True)
    expected = np.column_stack(to_utm.transform(soundings.xy[:, 0], soundings.xy[:, 1]))
    np.testing.assert_allclose(survey.soundings[0].xy, expected, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(survey.soundings[0].z, soundings.z)
    summary = crs_io.geodesic_summary(survey)
    assert summary["utm_zones"] == [18]
    eps = 1e-9  # lon/lat back from UTM round to within a few ulps of the box
    assert -76.56 - eps <= summary["west"] < summary["east"] <= -76.36 + eps
    assert 38.40 - eps <= summary["south"] < summary["north"] <= 38.80 + eps
    assert 1e8 < summary["area_m2"] < 17.5e3 * 44.5e3


@pytest.mark.filterwarnings("ignore:'crs' was not provided")
def test_file_without_crs_refused_unless_assumed(tmp_path: Path) -> None:
    path = tmp_path / "nocrs.gpkg"
    write_layer(
        path,
        "s",
        ["POINT (500000 4250000)"],
        {"depth": np.array([1.0])},
        geometry_type="Point",
        crs=None,
    )
    points = vector.read_points(path)
    assert points.crs is None
    with pytest.raises(SurveyError) as exc:
        crs_io.to_working_crs([points], [])
    assert one_line(exc) == f"{path}:s: no CRS; pass --assume-crs"
    assumed = vector.read_points(path, assume_crs="EPSG:32618")
    assert crs_io.to_working_crs([assumed], []).crs == "EPSG:32618"
    text = tmp_path / "nocrs.xyz"
    text.write_text("x y depth\n500000 4250000 1\n")
    with pytest.raises(SurveyError, match=f"{text}: no CRS"):
        crs_io.to_working_crs([xyz.read_xyz(text)], [])


def test_mixed_crs_inputs_agree(tmp_path: Path) -> None:
    lon = np.array([-76.50, -76.45, -76.40])
    lat = np.array([38.45, 38.50, 38.52])
    x, y = pyproj.Transformer.from_crs(4326, 26918, always_xy=True).transform(lon, lat)
    geo = tmp_path / "geo.gpkg"
    write_layer(
        geo,
        "s",
        [],
        {"depth": np.array([1.0, 2.0, 3.0])},
        geometry_type="Point",
        crs="EPSG:4326",
        wkb=list(shapely.to_wkb(shapely.points(lon, lat))),
    )
    utm = tmp_path / "nad83_utm.gpkg"
    line = shapely.linestrings(np.column_stack([x, y]))
    write_layer(
        utm, "l", [], geometry_type="LineString", crs="EPSG:26918", wkb=[shapely.to_wkb(line)]
    )
    soundings, line = vector.read_points(geo), vector.read_lines(utm, "breakline")
    survey = crs_io.to_working_crs([soundings], [line])
    assert survey.crs == "EPSG:32618"  # geographic soundings → WGS 84 / UTM 18N
    np.testing.assert_allclose(survey.lines[0].xy, survey.soundings[0].xy, rtol=0, atol=2.0)
    # Given a working CRS, both land in it; NAD83 input as the soundings keeps NAD83 UTM.
    given = crs_io.to_working_crs([soundings], [line], crs="EPSG:26918")
    assert given.crs == "EPSG:26918"
    np.testing.assert_allclose(given.lines[0].xy, np.column_stack([x, y]), atol=1e-9)
    np.testing.assert_allclose(given.soundings[0].xy, given.lines[0].xy, atol=1e-6)
    with pytest.raises(SurveyError, match="must be projected"):
        crs_io.to_working_crs([soundings], [line], crs="EPSG:4326")


def test_nad83_geographic_picks_nad83_utm() -> None:
    points = Points(
        xy=np.array([[-76.5, 38.5], [-76.4, 38.6]]),
        z=np.zeros(2),
        fid=np.arange(2),
        source="mem",
        crs="EPSG:4269",
    )
    assert crs_io.to_working_crs([points], []).crs == "EPSG:26918"


def test_two_utm_zones_noted() -> None:
    points = Points(
        xy=np.array([[-78.5, 38.5], [-77.5, 38.6], [-78.0, 38.9]]),
        z=np.zeros(3),
        fid=np.arange(3),
        source="mem",
        crs="EPSG:4326",
    )
    survey = crs_io.to_working_crs([points], [])
    assert any("spans UTM zones 17, 18" in note for note in survey.notes)
    assert crs_io.geodesic_summary(survey)["utm_zones"] == [17, 18]


@pytest.mark.parametrize("width", [500.0, 300_000.0])
def test_cheap_lonlat_box_holds_the_exact_extent(width: float) -> None:
    # Projected soundings (UTM 18N): the box from the bounding box's boundary contains the
    # extent of every vertex; 600 km wide spans zones 17-19, 1 km wide one zone.
    rng = np.random.default_rng(2)
    xy = rng.uniform([500_000.0 - width, 4_200_000.0], [500_000.0 + width, 4_300_000.0], (5000, 2))
    points = Points(
        xy=xy, z=np.zeros(len(xy)), fid=np.arange(len(xy)), source="m", crs="EPSG:32618"
    )
    crs_of = {id(points): pyproj.CRS.from_user_input("EPSG:32618")}
    exact = crs_io._lonlat_extent([points], crs_of, exact=True)
    cheap = crs_io._lonlat_extent([points], crs_of, exact=False)
    assert cheap[0] <= exact[0] and cheap[1] <= exact[1]
    assert cheap[2] >= exact[2] and cheap[3] >= exact[3]
    # Larger only by what the box's corners hold beyond the vertices (random points).
    assert np.allclose(cheap, exact, atol=0.05)
    survey = crs_io.to_working_crs([points], [])
    zones = crs_io.utm_zones(exact)
    noted = [note for note in survey.notes if "spans UTM zones" in note]
    if len(zones) > 1:  # named from the exact extent
        assert noted and f"spans UTM zones {', '.join(map(str, zones))};" in noted[0]
    else:
        assert not noted


def test_geodesic_area_of_a_known_square() -> None:
    # A 10 km square in UTM 18N: its geodesic area is within 0.1 % of 1e8 m² (scale ~0.9996).
    square = np.array(
        [
            [400000, 4250000],
            [410000, 4250000],
            [410000, 4260000],
            [400000, 4260000],
            [405000, 4255000],
        ],
        dtype=float,
    )
    points = Points(xy=square, z=np.zeros(5), fid=np.arange(5), source="mem", crs="EPSG:32618")
    summary = crs_io.geodesic_summary(crs_io.to_working_crs([points], []))
    assert summary["area_of"] == "soundings' convex hull"
    assert summary["area_m2"] == pytest.approx(1e8, rel=2e-3)


def test_vertical_datums_must_agree() -> None:
    a = Points(
        xy=np.array([[0.0, 0.0]]),
        z=np.array([-1.0]),
        fid=np.arange(1),
        source="a.xyz",
        crs="EPSG:32618",
        vertical_datum="MLLW",
    )
    b = Points(
        xy=np.array([[1.0, 0.0]]),
        z=np.array([-1.0]),
        fid=np.arange(1),
        source="b.xyz",
        crs="EPSG:32618",
        vertical_datum="LAT",
    )
    with pytest.raises(SurveyError, match=r"different vertical datums \(a.xyz: MLLW, b.xyz: LAT\)"):
        crs_io.to_working_crs([a, b], [])


# --- the real NOAA cell -------------------------------------------------------------------


def test_real_cell_read_chart() -> None:
    cell = _real_cell()
    chart = s57.read_chart(cell)
    assert set(chart) == {"SOUNDG", "DEPCNT", "COALNE", "LNDARE", "DRGARE"}
    soundings = chart["SOUNDG"]
    assert isinstance(soundings, Points) and len(soundings) == 3326
    assert soundings.z.min() == pytest.approx(-41.4) and soundings.z.max() == pytest.approx(-0.1)
    assert soundings.crs == "EPSG:4326" and soundings.vertical_datum == "MLLW"
    contours = chart["DEPCNT"]
    assert contours.kind == "contour" and len(contours.xy) == 49783 and contours.n_parts == 566
    assert set(np.unique(-contours.z)) <= {0.0, 1.8, 3.6, 5.4, 9.1, 10.9, 18.2, 36.5}
    assert chart["COALNE"].kind == "coastline" and len(chart["COALNE"].xy) == 60467
    assert np.isnan(chart["COALNE"].z).all()
    assert chart["LNDARE"].kind == "land" and len(chart["LNDARE"].xy) == 66786  # points dropped
    assert chart["DRGARE"].kind == "breakline" and len(chart["DRGARE"].xy) == 115
    assert np.isnan(chart["DRGARE"].z).all()
    assert s57.chart_datums(cell) == {"sounding_datum": "MLLW", "vertical_datum": "MHW"}
    survey = crs_io.to_working_crs([soundings], [chart[k] for k in ("DEPCNT", "COALNE")])
    assert survey.crs == "EPSG:32618" and survey.vertical_datum == "MLLW"


def test_real_cell_layers_by_s57_name() -> None:
    cell = _real_cell()
    by_spec = vector.read_points(f"{cell}:SOUNDG")  # DEPTH field: positive down by default
    assert len(by_spec) == 3326 and (by_spec.z < 0).all()
    assert vector.read_points(cell).source == f"{cell}:SOUNDG"  # a cell defaults to SOUNDG
    assert vector.read_lines(f"{cell}:DEPCNT", "contour").n_parts == 566
    info = {d["name"]: d for d in layers.describe(cell)}
    assert info["SOUNDG"]["features"] == 3326
    assert info["SOUNDG"]["z_range"]["source"] == "DEPTH"
    assert info["DEPCNT"]["z_range"]["max"] == pytest.approx(36.5)
    with pytest.raises(SurveyError, match=r"no layer 'NOPE'"):
        vector.read_points(f"{cell}:NOPE")


def test_point_wkb_fast_path_matches_shapely(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    xyz_values = rng.uniform(-1e3, 1e3, (50, 3))
    for geometry_type, include_z in (("Point Z", True), ("Point", False)):
        path = tmp_path / f"p{include_z}.gpkg"
        geoms = shapely.points(xyz_values if include_z else xyz_values[:, :2])
        write_layer(
            path,
            "p",
            [],
            {"depth": xyz_values[:, 2]},
            geometry_type=geometry_type,
            wkb=list(shapely.to_wkb(geoms)),
        )
        fast = vector.read_points(path, z_field="depth")
        np.testing.assert_array_equal(fast.xy, xyz_values[:, :2])
        np.testing.assert_array_equal(fast.z, -xyz_values[:, 2])
        np.testing.assert_array_equal(fast.fid, np.arange(1, 51))
    # A layer mixing points and multipoints takes the shapely path and says the same.
    mixed = tmp_path / "mixed.gpkg"
    write_layer(
        mixed, "p", ["POINT Z (1 2 3)", "MULTIPOINT Z ((4 5 6), (7 8 9))"], geometry_type="Unknown"
    )
    points = vector.read_points(mixed, z_positive="up")
    np.testing.assert_array_equal(points.xy, [[1, 2], [4, 5], [7, 8]])
    np.testing.assert_array_equal(points.fid, [1, 2, 2])


def test_empty_point_names_the_feature(tmp_path: Path) -> None:
    path = tmp_path / "ep.gpkg"
    write_layer(
        path,
        "p",
        ["POINT (1 2)", "POINT EMPTY"],
        {"depth": np.array([1.0, 2.0])},
        geometry_type="Point",
    )
    with pytest.raises(SurveyError) as exc:
        vector.read_points(path)
    assert one_line(exc) == f"{path}:p: feature 2: empty geometry"


def _read_everything(path: Path) -> list:
    out: list = [vector.read_points(f"{path}:soundings")]
    for layer, kind in (("coastline", "coastline"), ("contours", "contour"), ("land", "land")):
        out.append(vector.read_lines(f"{path}:{layer}", kind))
    return out


def test_arrow_and_feature_reads_agree(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("pyarrow")
    read = {}
    for flag in (True, False):
        monkeypatch.setattr(vector, "USE_ARROW", flag)
        read[flag] = _read_everything(SAMPLE_GPKG)
    for arrow, features in zip(read[True], read[False]):
        assert type(arrow) is type(features)
        for name, value in vars(features).items():
            other = getattr(arrow, name)
            if isinstance(value, np.ndarray):
                np.testing.assert_array_equal(other, value, err_msg=name)
                assert other.dtype == value.dtype, name
            else:
                assert other == value, name
