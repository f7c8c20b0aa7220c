#!/usr/bin/env bash
# Fresh machine → conforming TIN of the bundled NOAA sample (Cove Point, Chesapeake Bay).
# Creates .venv, builds and installs tin-refine (Rust through maturin), runs the main job.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
python3 -m venv .venv
.venv/bin/pip install --quiet --upgrade pip
.venv/bin/pip install --quiet .
.venv/bin/tin-refine triangulate sample_surveys/noaa_us4md81m/cove_point.npz \
    -o cove_point_tin.npz --check --overwrite --report cove_point_tin.json
echo "summary: cove_point_tin.json; TIN arrays: cove_point_tin.npz"
