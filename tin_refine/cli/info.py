"""``tin-refine info FILE``: layers, geometry types, CRS, feature counts and Z ranges."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from .common import add_log_flags


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "info",
        help="list the layers of a survey file",
        description="Lists each layer of FILE with its geometry type, CRS, feature count, "
        "Z range and fields (GeoPackage, Shapefile, S-57 cell, XYZ/CSV text, ...).",
    )
    p.add_argument("file", type=Path, help="file to describe")
    p.add_argument("--json", action="store_true", help="print the listing as JSON")
    add_log_flags(p)
    p.set_defaults(run=run, done=lambda args, summary: "")


def run(args: argparse.Namespace) -> None:
    from ..io.layers import describe

    layers = describe(args.file)
    if args.json:
        print(json.dumps({"file": str(args.file), "layers": layers}, indent=2, default=str))
        return
    print(f"{args.file}: {len(layers)} layer{'s' if len(layers) != 1 else ''}")
    for layer in layers:
        print(_line(layer))
    return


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
