"""Draws docs/cove_point_tin.png, the README's picture: the quick look of the HTML quality
report of the bundled Cove Point sample (depth ramp, constraints by kind, Steiner points).

    python scripts/plot_sample.py      # needs the io extras (pyogrio, pyproj, matplotlib)
"""

from __future__ import annotations

import base64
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
                "--report-html", str(html), "-q",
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


if __name__ == "__main__":
    run()
