"""``tin-refine info FILE``: layers, geometry types, CRS, feature counts and Z ranges of a
survey file; bands, CRS with its vertical part, nodata and statistics of a raster; counts
of a TIN or mesh tin-refine wrote (:mod:`tin_refine.io.product_info`)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from .common import add_log_flags


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "info",
        help="describe a survey file, a raster or a TIN/mesh",
        description="Lists each layer of FILE with its geometry type, CRS, feature count, "
        "Z range and fields (GeoPackage, Shapefile, S-57 cell, XYZ/CSV text, ...); for a "
        "GeoPackage TIN also its triangles, vertices by source and constraint edges by "
        "kind; for a raster (.tif, .bag, .h5, .nc) its bands with their descriptions, CRS "
        "with its vertical part, nodata and statistics; for LandXML (.xml) and 2DM its "
        "counts, Z range and CRS.",
    )
    p.add_argument("file", type=Path, help="file to describe")
    p.add_argument("--json", action="store_true", help="print the listing as JSON")
    add_log_flags(p)
    p.set_defaults(run=run, done=lambda args, summary: "")


def run(args: argparse.Namespace) -> None:
    from ..io.layers import describe
    from ..io.product_info import describe_product, describe_tin_gpkg, is_product

    if is_product(args.file) and not _is_survey_xml(args.file):
        info = describe_product(args.file)
        if args.json:
            print(json.dumps(info, indent=2, default=str))
        else:
            print("\n".join(product_lines(info)))
        return
    layers = describe(args.file)
    tin = describe_tin_gpkg(args.file, layers) if args.file.suffix.lower() == ".gpkg" else None
    if args.json:
        out: dict[str, Any] = {"file": str(args.file), "layers": layers}
        if tin:
            out["tin"] = tin
        print(json.dumps(out, indent=2, default=str))
        return
    print(f"{args.file}: {len(layers)} layer{'s' if len(layers) != 1 else ''}")
    for layer in layers:
        print(_line(layer))
    if tin:
        print(_tin_text(tin))
    return


def _is_survey_xml(path: Path) -> bool:
    """A ``.xml`` that is not LandXML (GML soundings, say) is read as a survey file."""
    if path.suffix.lower() != ".xml" or not path.is_file():
        return False
    with open(path, "rb") as f:
        return b"LandXML" not in f.read(4096)


def _tin_text(tin: dict[str, Any]) -> str:
    parts = [f"  TIN: {tin['triangles']:,} triangles, {tin['vertices']:,} vertices"]
    for key, what in (("vertices_by_source", "vertices by source"),
                      ("constraint_edges_by_kind", "constraint edges by kind")):  # fmt: skip
        if tin.get(key):
            parts.append(f"  {what}: " + ", ".join(f"{k} {v:,}" for k, v in tin[key].items()))
    if "vertices_with_stated_uncertainty" in tin:
        parts.append(f"  vertices with a stated uncertainty: {tin['vertices_with_stated_uncertainty']:,}")
    return "\n".join(parts)


def _crs_text(crs: dict[str, Any] | None) -> str:
    if not crs:
        return "CRS none"
    h = crs.get("horizontal") or {}
    text = f"CRS {h.get('name') or crs.get('name')}"
    if h.get("epsg"):
        text += f" (EPSG:{h['epsg']})"
    v = crs.get("vertical")
    if v:
        code = f" (EPSG:{v['epsg']})" if v.get("epsg") else ""
        text += f"; vertical {v['name']}{code}, datum {v.get('datum')}, axis {v.get('axis')}"
    else:
        text += "; no vertical CRS"
    return text


def _number(v: Any) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def _raster_lines(r: dict[str, Any], indent: str) -> list[str]:
    lines = [
        (f"{indent}{r['driver']} raster, {r['size'][0]} x {r['size'][1]} cells of "
        f"{_number(r['cell'][0])} x {_number(r['cell'][1])}, origin {_number(r['origin'][0])}, "
        f"{_number(r['origin'][1])}, {r.get('overviews', 0)} overviews"),
        f"{indent}{_crs_text(r.get('crs'))}",
    ]
    for b in r["bands"]:
        stats = (f"{b['valid']:,} valid, min {_number(b['min'])}, max {_number(b['max'])}, "
                 f"mean {_number(b['mean'])}" if b.get("valid") else "no valid cell")  # fmt: skip
        unit = f" {b['unit']}" if b.get("unit") else ""
        lines.append(
            f"{indent}  band {b['band']} {b['description'] or '(no description)'}: "
            f"{b['dtype']}{unit}, nodata {_number(b['nodata'])}, {stats}"
        )
    return lines


def product_lines(info: dict[str, Any]) -> list[str]:
    """The plain-text listing of :func:`~tin_refine.io.product_info.describe_product`."""
    head = f"{info['file']}: {info['kind']}"
    if info["kind"] == "raster":
        if "variables" in info:
            lines = [f"{head}, {len(info['variables'])} variables"]
            for name, r in info["variables"].items():
                lines.append(f"  {name}:")
                lines += _raster_lines(r, "    ")
            return lines
        return [head, *_raster_lines(info, "  ")]
    z = lambda r: f", Z {r['min']:.6g} … {r['max']:.6g} (up)" if r else ""
    if info["kind"] == "2DM mesh":
        return [
            f"{head} {info.get('name') or ''}".rstrip(),
            f"  {info['nodes']:,} nodes, {info['triangles']:,} triangles{z(info['z_range'])}",
            f"  {_crs_text(info.get('crs'))}"
            + (f" (from {', '.join(info['crs_sidecars'])})" if info.get("crs_sidecars") else ""),
        ]
    lines = [head, (f"  {_crs_text(info.get('crs'))}; vertical datum "
             f"{info.get('vertical_datum') or 'not stated'}")]  # fmt: skip
    for s in info["surfaces"]:
        lines.append(f"  surface {s['name']}: {s['points']:,} points, {s['faces']:,} faces"
                     f"{z(s['z_range'])}")  # fmt: skip
    return lines


def _line(layer: dict[str, Any]) -> str:
    parts = [
        f"  {layer.get('name')}",
        f"{layer.get('geometry_type')}",
        f"{layer.get('features')} features",
        f"CRS {layer.get('crs') or 'none'}",
    ]
    z = layer.get("z_range")
    if z:
        parts.append(_z_text(z))
    fields = layer.get("fields")
    if fields:
        parts.append("fields: " + ", ".join(map(str, fields)))
    return " | ".join(parts)


def _z_text(z: Any) -> str:
    if isinstance(z, dict):
        inner = ", ".join(f"{k} {v}" for k, v in z.items())
        return f"Z {inner}"
    return f"Z {z}"
