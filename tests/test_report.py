"""The HTML quality report: one self-contained file that parses, embeds valid PNGs, shows
the build's figures, refers to nothing outside itself and is written atomically; and
``tin-refine build --report-html`` end to end on the synthetic harbour."""

from __future__ import annotations

import base64
import html
import io
import json
import re
import struct
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from tin_refine.errors import OutputError
from tin_refine.pipeline import build_tin
from tin_refine.products import report, report_data, report_figures
from tin_refine.products.report import write_report_html
from tin_refine.survey import Lines, Points, Survey

ROOT = Path(__file__).resolve().parents[1]
HARBOUR = ROOT / "sample_surveys" / "synthetic_harbour" / "harbour.gpkg"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
CRS = "EPSG:32618"


class _Page(HTMLParser):
    """Collects what the tests look at: every tag's attributes, the table rows as cell
    texts, and the text of ``<pre>`` blocks."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.rows: list[list[str]] = []
        self.pres: list[str] = []
        self._cell: list[str] | None = None
        self._pre: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag == "tr":
            self.rows.append([])
        elif tag in ("td", "th"):
            self._cell = []
        elif tag == "pre":
            self._pre = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.rows[-1].append("".join(self._cell).strip())
            self._cell = None
        elif tag == "pre" and self._pre is not None:
            self.pres.append("".join(self._pre))
            self._pre = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)
        if self._pre is not None:
            self._pre.append(data)

    def value(self, key: str) -> str:
        """The value cell of the table row whose key cell is ``key``."""
        for row in self.rows:
            if len(row) == 3 and row[1] == key:
                return row[2]
        raise KeyError(key)


def parse(text: str) -> _Page:
    page = _Page()
    page.feed(text)
    page.close()
    return page


def png_size(data: bytes) -> tuple[int, int]:
    """Width and height from a PNG's IHDR chunk, after checking the signature."""
    assert data[:8] == PNG_SIGNATURE
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def small_survey() -> Survey:
    """A 200 m square of soundings on a sloping bed, a 3-D breakline across it that needs
    Steiner points, and a square island of land, in UTM 18N."""
    rng = np.random.default_rng(4)
    xy = rng.uniform(0.0, 200.0, (400, 2)) + [370_000.0, 4_250_000.0]
    z = -5.0 - 0.05 * (xy[:, 0] - 370_000.0)
    soundings = Points(xy=xy, z=z, fid=np.arange(len(z)), source="test:soundings", crs=CRS)
    line = np.array([[370_010.0, 4_250_100.0], [370_190.0, 4_250_105.0]])
    breakline = Lines(
        xy=line,
        z=np.array([-6.0, -14.0]),
        parts=np.array([0, 2]),
        fid=np.array([1]),
        kind="breakline",
        source="test:breaklines",
        crs=CRS,
    )
    ring = np.array([[370_040.0, 4_250_030.0], [370_070.0, 4_250_030.0], [370_070.0, 4_250_060.0],
                     [370_040.0, 4_250_060.0], [370_040.0, 4_250_030.0]])  # fmt: skip
    land = Lines(
        xy=ring,
        z=np.full(5, np.nan),
        parts=np.array([0, 5]),
        fid=np.array([1]),
        kind="land",
        source="test:land",
        crs=CRS,
    )
    return Survey(soundings=[soundings], lines=[breakline, land], crs=CRS, vertical_datum="MLLW")


@pytest.fixture(scope="module")
def tin():
    surface = build_tin(small_survey())
    assert surface.report["steiner_added"] > 0  # so the quick look marks some
    return surface


@pytest.fixture(scope="module")
def page_text(tin, tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "report.html"
    assert write_report_html(tin, out) == out
    return out.read_text(encoding="utf-8")


def test_report_parses_and_embeds_valid_pngs(page_text):
    page = parse(page_text)
    assert page_text.startswith("<!DOCTYPE html>")
    images = [attrs["src"] for tag, attrs in page.tags if tag == "img"]
    # depth, uncertainty and flag maps, uncertainty histogram, triangle shape, timings
    assert len(images) == 6
    import matplotlib.image as mpimg

    for src in images:
        assert src.startswith("data:image/png;base64,")
        data = base64.b64decode(src.split(",", 1)[1], validate=True)
        width, height = png_size(data)
        assert width >= 300 and height >= 200
        pixels = mpimg.imread(io.BytesIO(data), format="png")
        assert pixels.shape[:2] == (height, width)
        assert np.ptp(pixels[..., :3]) > 0  # not a blank picture


def test_report_has_no_external_references(page_text):
    page = parse(page_text)
    for tag, attrs in page.tags:
        assert tag not in ("link", "script", "iframe", "object", "embed"), tag
        for name in ("src", "href", "data", "srcset"):
            value = attrs.get(name)
            if value is not None:
                assert value.startswith("data:"), (tag, name, value[:60])
    assert "url(" not in page_text  # no CSS fetches either


def test_report_shows_the_build_figures(tin, page_text):
    page = parse(page_text)
    rep = tin.report
    for key in ("soundings_read", "soundings_merged", "steiner_added", "vertices", "triangles"):
        assert page.value(key) == f"{rep[key]:,}", key
    assert page.value("crs") == CRS
    assert page.value("vertical_datum") == "MLLW"
    assert page.value("z_convention") == "elevation positive up; depth = -z"
    assert float(page.value("aar_mean")) == pytest.approx(rep["quality"]["aar_mean"], abs=1e-4)
    for stage in ("merge", "engine", "z", "domain"):
        assert page.value(stage).split()[0] == f"{rep['timings'][stage]:.4f}"
    # depth, positive down, of the deepest vertex
    deepest = [row for row in page.rows if row and row[0].startswith("deepest depth")]
    assert float(deepest[0][2]) == pytest.approx(float(tin.depth.max()), abs=1e-4)
    assert "positive down" in page_text


def test_report_json_block_is_the_summary(tin, page_text):
    (block,) = parse(page_text).pres[-1:]
    assert json.loads(block) == json.loads(json.dumps(tin.report, default=str))


def test_report_counts_vertex_sources_and_constraint_kinds(tin, page_text):
    rows = {row[0]: row[2] for row in parse(page_text).rows if len(row) == 3}
    assert rows["steiner"] == f"{tin.report['steiner_added']:,}"
    n_land = int((tin.constraint_kind == 3).sum())  # LINE_KINDS index of "land"
    assert n_land > 0 and rows["land"] == f"{n_land:,}"


def test_summary_argument_adds_geodesic_extent(tin, tmp_path):
    summary = {**tin.report, "geodesic": {"west": -76.5, "area_m2": 40000.0, "utm_zones": [18]}}
    out = write_report_html(tin, tmp_path / "r.html", summary=summary)
    page = parse(out.read_text(encoding="utf-8"))
    assert page.value("west") == "-76.5"
    assert page.value("area_m2") == "40,000.0"
    assert page.value("utm_zones") == "18"


def test_huge_tins_are_thinned_and_say_so(tin, tmp_path, monkeypatch):
    monkeypatch.setattr(report_figures, "MESH_EDGE_LIMIT", 10)
    monkeypatch.setattr(report_figures, "CONSTRAINT_EDGE_LIMIT", 5)
    monkeypatch.setattr(report_figures, "STEINER_MARKER_LIMIT", 2)
    text = write_report_html(tin, tmp_path / "r.html").read_text(encoding="utf-8")
    assert "Triangle edges not drawn" in text
    assert "One constraint edge in" in text
    assert "One Steiner point in" in text
    assert text.count("data:image/png;base64,") == 6


def test_existing_report_needs_overwrite(tin, tmp_path):
    out = tmp_path / "r.html"
    out.write_text("old")
    with pytest.raises(OutputError, match="exists"):
        write_report_html(tin, out)
    assert out.read_text() == "old"
    write_report_html(tin, out, overwrite=True)
    assert out.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.html"]


def test_failed_report_leaves_nothing_behind(tin, tmp_path, monkeypatch):
    def boom(*args, **kwargs):
        raise RuntimeError("drawing failed")

    out = tmp_path / "r.html"
    out.write_text("old")
    monkeypatch.setattr(report, "_histograms_html", boom)
    with pytest.raises(RuntimeError, match="drawing failed"):
        write_report_html(tin, out, overwrite=True)
    assert out.read_text() == "old"
    monkeypatch.setattr(Path, "write_text", boom)
    with pytest.raises(RuntimeError, match="drawing failed"):
        write_report_html(tin, tmp_path / "new.html")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.html"]


def test_missing_directory_is_refused(tin, tmp_path):
    with pytest.raises(OutputError, match="does not exist"):
        write_report_html(tin, tmp_path / "nowhere" / "r.html")


def test_report_leaves_pyplot_alone(tin, tmp_path):
    had_pyplot = "matplotlib.pyplot" in sys.modules
    write_report_html(tin, tmp_path / "r.html")
    assert ("matplotlib.pyplot" in sys.modules) == had_pyplot


def test_importing_the_module_does_not_import_matplotlib():
    code = "import sys, tin_refine.products.report; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-P", "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_html_escapes_text_from_the_summary(tin, tmp_path):
    summary = {**tin.report, "notes": ["<script>alert(1)</script> & more"]}
    text = write_report_html(tin, tmp_path / "r.html", summary=summary).read_text("utf-8")
    assert "<script>" not in text
    assert html.escape("<script>alert(1)</script> & more") in text


# --- the CLI ------------------------------------------------------------------------------


@pytest.fixture
def cli():
    for module in ("pyogrio", "pyproj", "shapely"):
        pytest.importorskip(module)
    from tin_refine.cli import main

    return main


def harbour_args(out: Path, *extra: str) -> list[str]:
    h = str(HARBOUR)
    return ["build", f"{h}:soundings", "--breaklines", f"{h}:breaklines",
            "--breaklines-z-positive", "up", "--coastline", f"{h}:coastline",
            "--coastline", f"{h}:land", "--boundary", f"{h}:boundary",
            "-o", str(out), "-q", *extra]  # fmt: skip


def test_cli_report_html_end_to_end(cli, tmp_path):
    html_out = tmp_path / "harbour.html"
    json_out = tmp_path / "harbour.json"
    code = cli(harbour_args(tmp_path / "t.gpkg", "--report-html", str(html_out),
                            "--report", str(json_out)))  # fmt: skip
    assert code == 0
    summary = json.loads(json_out.read_text())
    page = parse(html_out.read_text(encoding="utf-8"))
    assert page.value("soundings_read") == "7,164"
    assert page.value("soundings_merged") == "12"
    assert page.value("steiner_added") == f"{summary['steiner_added']:,}"
    assert page.value("crs") == "EPSG:32618"
    assert page.value("read").split()[0] == f"{summary['timings']['read']:.4f}"
    assert float(page.value("west")) == pytest.approx(summary["geodesic"]["west"], abs=1e-4)
    images = [a["src"] for t, a in page.tags if t == "img"]
    assert len(images) == 6
    for src in images:
        png_size(base64.b64decode(src.split(",", 1)[1]))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["harbour.html", "harbour.json", "t.gpkg"]


def test_cli_refuses_an_existing_report_before_building(cli, tmp_path, capsys):
    html_out = tmp_path / "harbour.html"
    html_out.write_text("old")
    code = cli(harbour_args(tmp_path / "t.gpkg", "--report-html", str(html_out)))
    assert code == 1
    assert "exists" in capsys.readouterr().err
    assert html_out.read_text() == "old"
    assert not (tmp_path / "t.gpkg").exists()  # refused before the work
    code = cli(harbour_args(tmp_path / "t.gpkg", "--report-html", str(html_out), "--overwrite"))
    assert code == 0
    assert html_out.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")


# --- issue 16: the report shows the surface ---------------------------------------------------


def test_report_maps_depth_uncertainty_and_flag_with_an_uncertainty_histogram(page_text):
    page = parse(page_text)
    alts = [attrs["alt"] for tag, attrs in page.tags if tag == "img"]
    assert alts[:4] == ["depth map", "uncertainty map", "flag map", "uncertainty histogram"]
    # the uncertainty figures are the quick-look grid's, not a JSON blob
    rows = {row[0]: row[2] for row in page.rows if len(row) == 3}
    assert float(rows["median, m"]) > 0 and float(rows["largest, m"]) >= float(rows["median, m"])


@pytest.mark.parametrize("kind", ["depth", "uncertainty", "flag"])
def test_each_map_has_a_scale_bar_and_its_legend_beside_it(tin, kind):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    grid, why = report_data.quicklook_grid(tin, tin.report)
    assert grid is not None, why
    draw = {"depth": lambda: report_figures.depth_map(tin, grid, tin.report)[0],
            "uncertainty": lambda: report_figures.uncertainty_map(tin, grid, tin.report),
            "flag": lambda: report_figures.flag_map(tin, grid, tin.report)}[kind]  # fmt: skip
    fig = draw()
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    the_map = fig.axes[0]
    bars = [ln for ln in the_map.get_lines() if ln.get_gid() == report_figures.SCALE_BAR_ID]
    assert len(bars) == 1
    (x0, x1), _ = bars[0].get_data()
    labels = [t.get_text() for t in the_map.texts if t.get_gid() == "scale-bar-label"]
    assert labels and labels[0].endswith(" m")
    assert float(labels[0].split()[0]) == pytest.approx(x1 - x0)  # map axes are in metres
    assert the_map.get_legend() is None  # nothing drawn over the data
    box = the_map.get_window_extent(renderer)
    for ax in fig.axes[1:]:
        for artist in [ax.get_legend(), *ax.texts, ax]:
            if artist is None or not artist.get_visible():
                continue
            other = artist.get_window_extent(renderer)
            if other.width and other.height and ax.axison is False and artist is ax:
                continue
            assert other.x0 >= box.x1 - 1, (kind, artist)  # beside the map, not over it


def test_thin_triangles_are_counted_and_explained(tin, page_text):
    from tin_refine.quality import triangle_min_angles

    angles = triangle_min_angles(tin.vertices, tin.triangles)
    thin = np.flatnonzero(angles < 1.0)
    constraint = {tuple(sorted(e)) for e in tin.constraint_edges.tolist()}
    on = sum(
        any(tuple(sorted((t[a], t[b]))) in constraint for a, b in ((0, 1), (1, 2), (2, 0)))
        for t in tin.triangles[thin].tolist()
    )
    assert len(thin) > 0
    sentence = html.unescape(page_text.split("<p class='thin'>", 1)[1].split("</p>", 1)[0])
    assert sentence.startswith(f"{len(thin):,} triangles have an angle under 1°")
    assert f"{on:,} of them" in sentence and "edge on a constraint" in sentence
    assert "conforming Delaunay" in sentence and "Steiner points" in sentence


def test_extents_are_given_to_the_metre(tin, tmp_path):
    summary = {**tin.report, "geodesic": {"west": -76.123456789, "east": -76.1, "south": 38.5,
                                          "north": 38.51234567}}  # fmt: skip
    page = parse(report.report_html(tin, summary=summary))
    assert page.value("west") == "-76.123457" and page.value("north") == "38.512346"
    lo, hi = tin.vertices.min(axis=0), tin.vertices.max(axis=0)
    rows = {row[0]: row[2] for row in page.rows if len(row) == 3}
    extent = rows["extent in the working CRS (x, y), to the metre"]
    assert extent.startswith(f"{lo[0]:.0f} … {hi[0]:.0f}, {lo[1]:.0f} … {hi[1]:.0f}")


def test_a_shoalest_depth_of_zero_is_not_printed_as_minus_zero(tin):
    from dataclasses import replace

    dry = replace(tin, z=tin.z - tin.z.max())  # the shoalest vertex at exactly 0 m
    assert str(float(dry.depth.min())) == "-0.0"  # the value that printed as "-0"
    text = report.report_html(dry)
    page = parse(text)
    rows = {row[0]: row[2] for row in page.rows if len(row) == 3}
    assert rows["shoalest depth, m (positive down)"] == "0"
    assert not re.search(r"(?<![\w.])-0(?![\d.])", html.unescape(text.split("<pre>", 1)[0]))


def test_timings_and_engine_internals_are_folded_away(page_text):
    body = page_text.split("<h2>Engine internals and timings</h2>", 1)[1]
    folded = body.split("<details>", 1)[1].split("</details>", 1)[0]
    assert "<h3>Timings</h3>" in folded and "<h3>JSON summary</h3>" in folded
    before = page_text.split("<h2>Engine internals and timings</h2>", 1)[0]
    assert "Timings" not in before and "Engine statistics" not in before
