"""``tin-refine grid``: a TIN GeoPackage in, a gridded surface (GeoTIFF/COG, BAG, S-102,
GMT netCDF) out. Also the ``--dem`` step of ``tin-refine build``."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from ..errors import InputError
from .common import CliError, Log, add_output_flags, need_module, reserve_outputs

FORMAT_CHOICES = ("tif", "cog", "bag", "s102", "nc")
S44_CHOICES = ("exclusive", "special", "1a", "1b", "2")


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "grid",
        help="grid a TIN into a raster with uncertainty (GeoTIFF/COG, BAG, S-102, netCDF)",
        description="Linear interpolation of the TIN at every cell centre; cells outside "
        "the water triangles are nodata. Writes elevation (positive up; S-102: depth "
        "positive down), a 95 % uncertainty and a measured/interpolated flag. The format "
        "follows the extension (.tif, .bag, .h5 = S-102 edition 3.0, .nc = GMT netCDF plus "
        "<stem>_std.nc) or --format.",
    )
    p.add_argument("tin", type=Path, help="TIN GeoPackage written by tin-refine build")
    p.add_argument("-o", "--output", type=Path, required=True, help="output raster")
    add_grid_options(p, cell_flag="--cell")
    p.add_argument("--format", choices=FORMAT_CHOICES, help="output format (default: by extension)")
    p.add_argument(
        "--template",
        type=Path,
        help="take origin, cell size and shape from this north-up raster (e.g. a GeoTIFF)",
    )
    p.add_argument(
        "--bounds",
        nargs=4,
        metavar=("XMIN", "YMIN", "XMAX", "YMAX"),
        help="grid extent (default: the TIN's, snapped outward to multiples of the cell)",
    )
    add_output_flags(p)
    p.set_defaults(run=run, done=done)


def add_grid_options(p: argparse.ArgumentParser, cell_flag: str) -> None:
    """Options of ``grid``."""
    p.add_argument(cell_flag, dest="cell", metavar="SIZE", help="cell size in CRS units (metres)")
    add_model_options(p)


def add_model_options(p: Any) -> None:
    """The uncertainty and metadata options shared by ``grid`` and ``build --dem``."""
    p.add_argument(
        "--s44-order",
        choices=S44_CHOICES,
        default="1a",
        help="IHO S-44 order whose allowance stands in for a vertex's uncertainty where the "
        "input states none (default: 1a)",
    )
    p.add_argument(
        "--max-distance",
        metavar="M",
        help="cells farther than M metres from every sounding are flagged extrapolated, "
        "without uncertainty (default: 3 median edges of the soundings' Delaunay TIN)",
    )
    p.add_argument(
        "--metadata",
        type=Path,
        metavar="F.toml",
        help="title, organisation, contact, licence, survey ids for BAG and S-102 "
        "(see tin_refine.products.metadata)",
    )


def done(args: argparse.Namespace, summary: dict[str, Any]) -> str:
    g = summary["grid"]
    return (
        f"{g['nx']} x {g['ny']} cells of {g['cell']:g} ({g['valid_cells']} with data, "
        f"{g['measured_adjacent_cells']} measured-adjacent) in {g['seconds']:.2f} s -> "
        + ", ".join(summary["outputs"])
    )


def parse_cell(text: Any) -> float:
    """``--cell``, by the rule the plugin's ``CELL_SIZE`` follows too."""
    from ..products.grid import check_cell_size

    try:
        return check_cell_size(text, "--cell")
    except InputError as exc:
        raise CliError(str(exc)) from None


def parse_distance(text: Any) -> float | None:
    """``--max-distance``: a positive length, by the cell size's rule."""
    from ..products.grid import check_cell_size

    if text is None:
        return None
    try:
        return check_cell_size(text, "--max-distance")
    except InputError as exc:
        raise CliError(str(exc)) from None


def _bounds(values: list[str] | None) -> tuple[float, ...] | None:
    if values is None:
        return None
    try:
        return tuple(float(v) for v in values)
    except ValueError:
        raise CliError(f"--bounds needs four numbers, got {' '.join(values)}") from None


#: Modules each raster format's writer needs beyond numpy.
_MODULES = {"tif": ("rasterio",), "cog": ("rasterio",), "bag": ("rasterio",), "s102": ("h5py",),
            "nc": ()}  # fmt: skip


def raster_outputs(output: Path, fmt: str | None) -> tuple[str, list[Path]]:
    """The format of ``output`` and every file its writer makes; refuses an unknown
    extension and a writer whose module is not installed."""
    from ..products.rasters import grid_format, output_paths

    fmt = grid_format(output, fmt)
    for module in _MODULES[fmt]:
        need_module(module, f"writing {output}")
    return fmt, output_paths(output, fmt)


def grid_and_write(
    surface,
    output: Path,
    *,
    cell: float | None,
    fmt: str | None = None,
    template: Path | None = None,
    bounds: tuple[float, ...] | None = None,
    order: str = "1a",
    max_distance: float | None = None,
    metadata: Path | None = None,
    overwrite: bool = False,
    inputs: list[Path] = (),
) -> dict[str, Any]:
    """Grid ``surface`` and write it; the summary figures of the grid."""
    from ..products.grid import UncertaintyModel, grid_surface
    from ..products.grid import summary as grid_summary
    from ..products.metadata import ProductMetadata, read_metadata
    from ..products.rasters import grid_format, s102_name_ok, write_grid

    meta = read_metadata(metadata) if metadata is not None else ProductMetadata()
    started = time.perf_counter()
    grid = grid_surface(
        surface,
        cell,
        bounds=bounds,
        template=template,
        model=UncertaintyModel(order=order, max_distance=max_distance),
    )
    gridded = time.perf_counter()
    written = write_grid(
        grid, output, format=fmt, overwrite=overwrite, inputs=inputs, metadata=meta
    )
    notes = []
    kind = grid_format(output, fmt)
    if kind in ("bag", "s102") and meta.missing():
        notes.append(
            f"{output}: no {', '.join(meta.missing())} given (--metadata F.toml); a chart "
            "office will ask for them"
        )
    if kind == "s102" and not s102_name_ok(output):
        notes.append(
            f"{output}: S-102 file names are 102, a 4-character producer code and up to 12 "
            "characters of identifier, .h5 (e.g. 102US00COVEPT01.h5)"
        )
    return {
        **grid_summary(grid),
        "notes": notes,
        "outputs": [str(p) for p in written],
        "seconds": gridded - started,
        "write_seconds": time.perf_counter() - gridded,
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    from ..io.read_tin import read_tin

    log = Log(args.quiet, ("read", "grid"))
    if args.template is None:
        cell = parse_cell(args.cell)
    elif args.cell is not None or args.bounds is not None:
        raise CliError("--template gives the grid: leave out --cell and --bounds")
    else:
        cell = None
    bounds = _bounds(args.bounds)
    if not args.tin.exists():
        raise CliError(f"{args.tin}: no such file")
    inputs = [args.tin] + ([args.template] if args.template else [])
    if args.metadata is not None and not args.metadata.is_file():
        raise CliError(f"{args.metadata}: no such metadata file")
    _, files = raster_outputs(args.output, args.format)
    reserve_outputs(args, inputs, files)
    started = time.perf_counter()
    log.progress("read", 0.0)
    surface = read_tin(args.tin)
    log.progress("read", 1.0)
    log.progress("grid", 0.0)
    figures = grid_and_write(
        surface,
        args.output,
        cell=cell,
        fmt=args.format,
        template=args.template,
        bounds=bounds,
        order=args.s44_order,
        max_distance=parse_distance(args.max_distance),
        metadata=args.metadata,
        overwrite=args.overwrite,
        inputs=inputs,
    )
    log.progress("grid", 1.0)
    for note in figures["notes"]:  # what a chart office will ask for, said, not only in JSON
        log.warning(note)
    return {
        "input": str(args.tin),
        "grid": figures,
        "outputs": figures["outputs"],
        "timings": {"total_with_io": time.perf_counter() - started},
    }


# ----------------------------------------------------------------- build --dem / --cell


def add_dem_options(p: argparse.ArgumentParser) -> None:
    """``--dem OUT`` and ``--cell SIZE`` of ``tin-refine build``."""
    g = p.add_argument_group("gridded surface")
    g.add_argument(
        "--dem",
        type=Path,
        metavar="OUT",
        help="also grid the TIN into OUT (.tif, .bag, .h5 = S-102, .nc; see tin-refine grid)",
    )
    g.add_argument("--cell", metavar="SIZE", help="cell size of --dem in metres (required)")
    add_model_options(g)


def check_dem(args: argparse.Namespace, inputs: list[Path]) -> None:
    """Refuse a bad ``--dem``/``--cell`` pairing before the build starts."""
    if args.dem is None:
        if args.cell is not None:
            raise CliError("--cell needs --dem")
        return
    if args.cell is None:
        raise CliError("--dem needs --cell")
    parse_cell(args.cell)
    parse_distance(args.max_distance)
    if args.metadata is not None and not args.metadata.is_file():
        raise CliError(f"{args.metadata}: no such metadata file")


def dem_outputs(args: argparse.Namespace) -> list[Path]:
    """The files ``--dem`` makes (none without it), for the reservation of every output."""
    if args.dem is None:
        return []
    return raster_outputs(args.dem, None)[1]


def check_dem_survey(args: argparse.Namespace, crs: str | None, datum: str | None) -> None:
    """What the ``--dem`` format needs of the survey (a CRS; S-102: WGS 84 / UTM and a
    vertical datum from the S-100 list), checked once the inputs are read."""
    if args.dem is None:
        return
    from ..products.rasters import grid_format, s100_vertical_datum, utm_epsg

    fmt = grid_format(args.dem)
    try:
        if fmt == "s102":
            utm_epsg(crs)
            s100_vertical_datum(datum)
        elif fmt == "bag" and not crs:
            raise CliError("a BAG needs a CRS; the survey has none")
    except (CliError, ValueError, OSError) as exc:
        raise CliError(f"{args.dem}: {exc}") from None


def check_dem_grid(args: argparse.Namespace, surface) -> None:
    """The ``--dem`` grid's size from ``--cell`` and the TIN's extent, before the TIN is
    written (a typo in ``--cell`` fails here, not after the TIN is on disk)."""
    if args.dem is None:
        return
    from ..products.grid import grid_geometry

    try:
        grid_geometry(surface, parse_cell(args.cell), None)
    except ValueError as exc:
        raise CliError(f"{args.dem}: {exc}") from None


def write_dem(surface, args: argparse.Namespace, inputs: list[Path]) -> dict[str, Any] | None:
    """Grid the built TIN into ``--dem`` (nothing without it); the summary figures."""
    if args.dem is None:
        return None
    return grid_and_write(
        surface,
        args.dem,
        cell=parse_cell(args.cell),
        order=args.s44_order,
        max_distance=parse_distance(args.max_distance),
        metadata=args.metadata,
        overwrite=args.overwrite,
        inputs=inputs,
    )
