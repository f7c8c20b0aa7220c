"""What ``tin-refine info`` says about the files tin-refine writes: rasters (GeoTIFF/COG,
BAG, S-102, netCDF) and TIN/mesh files (GeoPackage TIN, LandXML, 2DM).

Rasters are read with GDAL (rasterio): per band its description, type, unit, nodata and
statistics of the valid cells (count, min, max, mean), and the CRS with its vertical part
(a compound CRS's height CRS and axis, or the vertical CRS GDAL reads from a BAG); a
netCDF of several variables is described variable by variable. TIN files are counted:
triangles, vertices (by source in a GeoPackage TIN), constraint edges by kind, Z range,
CRS and vertical datum.
"""

from __future__ import annotations

import re
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SurveyError

RASTER_SUFFIXES = (".tif", ".tiff", ".bag", ".h5", ".nc")
MESH_SUFFIXES = (".xml", ".landxml", ".2dm")


def is_product(path: Path) -> bool:
    return path.suffix.lower() in RASTER_SUFFIXES + MESH_SUFFIXES


def describe_product(path: str | Path) -> dict[str, Any]:
    """The description of a raster or mesh file (see the module notes)."""
    path = Path(path)
    if not path.exists():
        raise SurveyError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix in RASTER_SUFFIXES:
        return describe_raster(path)
    if suffix == ".2dm":
        return describe_2dm(path)
    return describe_landxml(path)


# --- rasters ---------------------------------------------------------------------------------


def crs_parts(wkt: str | None) -> dict[str, Any] | None:
    """Horizontal and vertical parts of a CRS: names, EPSG codes, the vertical axis."""
    if not wkt:
        return None
    try:
        import pyproj

        crs = pyproj.CRS.from_user_input(wkt)
    except Exception:  # noqa: BLE001 - a CRS pyproj cannot read is shown as GDAL gives it
        return {"name": wkt[:80], "vertical": None}
    parts = crs.sub_crs_list if crs.is_compound else [crs]
    horizontal = next((c for c in parts if not c.is_vertical), None)
    vertical = next((c for c in parts if c.is_vertical), None)
    out: dict[str, Any] = {"name": crs.name}
    if horizontal is not None:
        out["horizontal"] = {"name": horizontal.name, "epsg": horizontal.to_epsg()}
    if vertical is not None:
        axis = vertical.axis_info[0] if vertical.axis_info else None
        out["vertical"] = {
            "name": vertical.name,
            "datum": vertical.datum.name if vertical.datum else None,
            "epsg": vertical.to_epsg(),
            "axis": f"{axis.name}, {axis.direction}" if axis else None,
        }
    else:
        out["vertical"] = None
    return out


def _band_stats(values: np.ndarray, nodata: float | None) -> dict[str, Any]:
    valid = np.isfinite(values)
    if nodata is not None and np.isfinite(nodata):
        valid &= values != nodata
    v = values[valid].astype(np.float64)
    if not v.size:
        return {"valid": 0}
    return {"valid": int(v.size), "min": float(v.min()), "max": float(v.max()),
            "mean": float(v.mean())}  # fmt: skip


def _raster_dataset(path: str) -> dict[str, Any]:
    import rasterio

    with rasterio.open(path) as src:
        t = src.transform
        bands = []
        for k in range(1, src.count + 1):
            nodata = src.nodatavals[k - 1]
            bands.append(
                {
                    "band": k,
                    "description": src.descriptions[k - 1] or "",
                    "dtype": src.dtypes[k - 1],
                    "unit": src.units[k - 1] or "",
                    "nodata": nodata,
                    **_band_stats(src.read(k), nodata),
                }
            )
        return {
            "driver": src.driver,
            "size": [src.width, src.height],
            "cell": [t.a, -t.e],
            "origin": [t.c, t.f],
            "crs": crs_parts(src.crs.to_wkt() if src.crs else None),
            "bands": bands,
            "overviews": len(src.overviews(1)) if src.count else 0,
            "tags": {k: v for k, v in src.tags().items() if len(v) <= 200},
        }


def describe_raster(path: Path) -> dict[str, Any]:
    import rasterio
    from rasterio.errors import RasterioIOError

    try:
        with warnings.catch_warnings():  # a netCDF container has no geotransform of its own
            warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
            with rasterio.open(path) as src:
                subdatasets = list(src.subdatasets) if not src.count else []
    except RasterioIOError as exc:
        raise SurveyError(f"{path}: GDAL cannot read it as a raster: {exc}") from None
    out: dict[str, Any] = {"file": str(path), "kind": "raster"}
    if subdatasets:
        out["variables"] = {_variable(s): _raster_dataset(s) for s in subdatasets}
    else:
        out |= _raster_dataset(str(path))
    return out


def _variable(subdataset: str) -> str:
    return subdataset.rsplit(":", 1)[-1]


# --- meshes ----------------------------------------------------------------------------------


def _z_range(z: np.ndarray) -> dict[str, Any] | None:
    z = z[np.isfinite(z)]
    if not z.size:
        return None
    return {"min": float(z.min()), "max": float(z.max()), "z_positive": "up"}


def describe_2dm(path: Path) -> dict[str, Any]:
    nodes, z, elements = 0, [], 0
    name = None
    with open(path, encoding="utf-8", errors="replace") as f:
        first = f.readline()
        if not first.startswith("MESH2D"):
            raise SurveyError(f"{path}: not a 2DM mesh (no MESH2D header)")
        for line in f:
            if line.startswith("ND "):
                nodes += 1
                z.append(float(line.split()[4]))
            elif line.startswith(("E3T ", "E4Q ")):
                elements += 1
            elif line.startswith("MESHNAME"):
                name = line.split(None, 1)[1].strip().strip('"')
    from .mesh2dm import crs_sidecars, read_sidecar_crs

    crs = read_sidecar_crs(path)
    return {
        "file": str(path),
        "kind": "2DM mesh",
        "name": name,
        "nodes": nodes,
        "triangles": elements,
        "z_range": _z_range(np.asarray(z)),
        "crs": crs_parts(crs),
        "crs_sidecars": [str(p) for p in crs_sidecars(path) if p.exists()],
    }


def describe_landxml(path: Path) -> dict[str, Any]:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise SurveyError(f"{path}: not an XML file: {exc}") from None
    if not root.tag.endswith("LandXML"):
        raise SurveyError(f"{path}: not a LandXML file (root element {root.tag})")

    def local(e: ET.Element) -> str:
        return e.tag.rsplit("}", 1)[-1]

    surfaces = []
    coordinate: dict[str, str] = {}
    for e in root.iter():
        if local(e) == "CoordinateSystem":
            coordinate = dict(e.attrib)
        if local(e) != "Surface":
            continue
        points = faces = 0
        z: list[float] = []
        for child in e.iter():
            tag = local(child)
            if tag == "P":
                points += 1
                values = (child.text or "").split()
                if len(values) == 3:
                    z.append(float(values[2]))
            elif tag == "F":
                faces += 1
        surfaces.append({"name": e.get("name"), "points": points, "faces": faces,
                         "z_range": _z_range(np.asarray(z))})  # fmt: skip
    epsg = coordinate.get("epsgCode")
    wkt = coordinate.get("ogcWktCode") or (f"EPSG:{epsg}" if epsg else None)
    return {
        "file": str(path),
        "kind": "LandXML",
        "surfaces": surfaces,
        "crs": crs_parts(wkt),
        "vertical_datum": coordinate.get("verticalDatum"),
    }


def describe_tin_gpkg(path: Path, layers: list[dict[str, Any]]) -> dict[str, Any] | None:
    """Counts of a GeoPackage TIN (``triangles`` and ``vertices`` layers), or ``None``."""
    names = {layer["name"] for layer in layers}
    if not {"triangles", "vertices"} <= names:
        return None
    from pyogrio import raw

    from ..survey import LINE_KINDS, VERTEX_SOURCES

    def counts(layer: str, field: str, names_of: tuple[str, ...]) -> dict[str, int]:
        _, _, _, values = raw.read(str(path), layer=layer, columns=[field], read_geometry=False)
        found, n = np.unique(np.asarray(values[0]), return_counts=True)
        return {str(names_of[int(k)]) if _is_code(k, names_of) else str(k): int(c)
                for k, c in zip(found, n)}  # fmt: skip

    by_name = {layer["name"]: layer for layer in layers}
    out: dict[str, Any] = {
        "triangles": by_name["triangles"]["features"],
        "vertices": by_name["vertices"]["features"],
    }
    if "source" in by_name["vertices"].get("fields", []):
        out["vertices_by_source"] = counts("vertices", "source", VERTEX_SOURCES)
    edges = by_name.get("constraint_edges")
    if edges and "kind" in edges.get("fields", []):
        out["constraint_edges_by_kind"] = counts("constraint_edges", "kind", LINE_KINDS)
    if "uncertainty" in by_name["vertices"].get("fields", []):
        _, _, _, values = raw.read(str(path), layer="vertices", columns=["uncertainty"],
                                   read_geometry=False)  # fmt: skip
        u = np.asarray(values[0], dtype=np.float64)
        out["vertices_with_stated_uncertainty"] = int(np.isfinite(u).sum())
    return out


def _is_code(value: Any, names: tuple[str, ...]) -> bool:
    return bool(re.fullmatch(r"\d+", str(value))) and int(value) < len(names)
