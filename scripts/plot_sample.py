"""Draws docs/cove_point_tin.png, the README's picture: the quick look of the HTML quality
report of the bundled Cove Point sample (depth ramp, constraints by kind, Steiner points),
and writes the README's caption from the same run's summary (so its counts are the run's).

    python scripts/plot_sample.py      # needs the io extras (pyogrio, pyproj, matplotlib)
"""

from __future__ import annotations

import base64
import json
import re
import tempfile
from pathlib import Path

from tin_refine.cli import main

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_surveys/noaa_us4md81m/cove_point.gpkg"


def run() -> None:
    s = str(SAMPLE)
    with tempfile.TemporaryDirectory() as tmp:
        html = Path(tmp) / "report.html"
        code = main(
            [
                "build", f"{s}:soundings", "--contours", f"{s}:contours",
                "--breaklines", f"{s}:channels", "--coastline", f"{s}:coastline",
                "--coastline", f"{s}:land", "-o", str(Path(tmp) / "tin.gpkg"),
                "--report-html", str(html), "--report", str(Path(tmp) / "tin.json"), "-q",
            ]
        )  # fmt: skip
        if code != 0:
            raise SystemExit(code)
        first = re.search(r"data:image/png;base64,([A-Za-z0-9+/=]+)", html.read_text())
        if first is None:
            raise SystemExit("the report has no image")
        out = ROOT / "docs/cove_point_tin.png"
        out.write_bytes(base64.b64decode(first.group(1)))
        print(out)
        summary = json.loads((Path(tmp) / "tin.json").read_text())
    readme = ROOT / "README.md"
    readme.write_text(with_caption(readme.read_text(), summary))
    print(readme)


def caption(summary: dict) -> str:
    """The README's caption of the sample picture, from a build's summary."""
    segments = f"{summary['constraint_segments']:,}".replace(",", " ")
    return (
        f"*The bundled sample (`bash scripts/run-sample.sh`): {summary['soundings_read']} "
        "charted soundings, depth contours,\ndredged channels, coastline and land of NOAA "
        f"ENC US4MD81M; {segments} constraint segments; ETCM\n"
        f"adds {summary['steiner_added']} points; land (west) removed by flood fill from the "
        "coastline and land areas. Depths\nbelow MLLW. Not for navigation.*"
    )


CAPTION = re.compile(r"(<!-- sample-caption[^>]*-->\n).*?(\n<!-- /sample-caption -->)", re.DOTALL)


def with_caption(readme: str, summary: dict) -> str:
    """``readme`` with the text between the sample-caption markers replaced."""
    if not CAPTION.search(readme):
        raise SystemExit("README.md has no sample-caption markers")
    return CAPTION.sub(lambda m: m.group(1) + caption(summary) + m.group(2), readme)


if __name__ == "__main__":
    run()
