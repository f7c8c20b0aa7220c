#!/usr/bin/env bash
# Fresh machine → conforming TIN with Z of the bundled NOAA sample (Cove Point and Parker
# Creek, Chesapeake Bay): soundings, depth contours, dredged channels, coastline and land
# from chart cell US4MD81M.
# Creates .venv, builds and installs tin-refine with its I/O extras (Rust through maturin),
# then runs the main job, `tin-refine build`.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
python3 -m venv .venv
.venv/bin/pip install --quiet --upgrade pip
.venv/bin/pip install --quiet ".[io]"
S=sample_surveys/noaa_us4md81m/cove_point.gpkg
mkdir -p sample_output
.venv/bin/tin-refine build "$S:soundings" \
    --contours "$S:contours" --breaklines "$S:channels" \
    --coastline "$S:coastline" --coastline "$S:land" \
    -o sample_output/cove_point_tin.gpkg -o sample_output/cove_point_tin.xml \
    -o sample_output/cove_point_tin.2dm \
    --dem sample_output/cove_point_dem.tif --cell 10 \
    --report-html sample_output/cove_point_report.html \
    --report sample_output/cove_point_tin.json --check --overwrite
echo "outputs in sample_output/: TIN GeoPackage (open in QGIS), LandXML, 2DM mesh,"
echo "10 m DEM with uncertainty (GeoTIFF), HTML quality report, JSON summary"
