"""What the TAN rasters say about themselves (dataset tags), shared by the command line's
writers (rasterio) and the QGIS plugin's (QGIS's GDAL): text only."""

from __future__ import annotations

import numpy as np

from .cellmap import TanMap

FORMULAS = (
    "J = sum over the map cells a fix reads of g g^T / (sigma_s^2/n + sigma_m^2), g the "
    "depth gradient of the TIN's plane, n the footprints averaged in a cell, sigma_m = "
    "95% uncertainty / 1.96; position_bound_m = sqrt(trace(J^-1)); worst_axis_m = "
    "sqrt(lambda_max(J^-1)); see docs/tan.md"
)


def tan_tags(tan: TanMap) -> dict[str, str]:
    """Dataset tags of a TAN map raster."""
    from ..rasters import sign_tags

    o = tan.options
    base = sign_tags(tan.grid)
    return {
        "TAN_PRODUCT": "terrain-aided navigation map: terrain information and position "
        "bound of a fix at each cell",
        "TAN_WINDOW_M": f"{tan.window_m:g}",
        "TAN_FIX": f"{o.window:g} m of track along heading {o.heading:g} deg (clockwise "
        f"from grid north) through the cell, {tan.fix_cells} map cells, "
        f"{tan.fix_footprints} depths",
        "TAN_SENSOR": o.sensor.describe(),
        "TAN_CLASSES": "suitability 0 none, 1 poor, 2 fair, 3 good; " + o.thresholds.describe(),
        "TAN_FORMULAS": FORMULAS,
        "TAN_MAP_UNCERTAINTY": "sigma_m = U95 / 1.96 of the DEM; " + base["UNCERTAINTY"],
        "DEPTH_POSITIVE": "down (gradients are of depth)",
        "VERTICAL_DATUM": base["VERTICAL_DATUM"],
        "GENERATOR": base["GENERATOR"],
        "INFINITE_VALUES": "position_bound_m and worst_axis_m are +inf where no fix is "
        "possible (J singular: flat, or the same along one axis)",
    }


def band_statistics(values: np.ndarray) -> dict[str, str]:
    """GDAL's ``STATISTICS_*`` band items over the finite values: stored in the file, they
    are what GDAL and QGIS stretch a band by, so the infinite bounds of flat seabed do not
    make every band's range infinite."""
    finite = values[np.isfinite(values)]
    if not finite.size:
        return {}
    return {
        "STATISTICS_MINIMUM": f"{float(finite.min())!r}",
        "STATISTICS_MAXIMUM": f"{float(finite.max())!r}",
        "STATISTICS_MEAN": f"{float(finite.mean(dtype=np.float64))!r}",
        "STATISTICS_STDDEV": f"{float(finite.std(dtype=np.float64))!r}",
        "STATISTICS_VALID_PERCENT": f"{100.0 * np.count_nonzero(~np.isnan(values)) / values.size:.4g}",
    }
