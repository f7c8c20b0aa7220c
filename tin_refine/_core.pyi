from collections.abc import Callable
from typing import Any

import numpy as np

__version__: str

def conforming_delaunay(
    points: np.ndarray,
    segments: np.ndarray,
    method: str = "etcm",
    max_steiner: int | None = None,
    timeout: float | None = None,
    cancel: Callable[[], object] | None = None,
) -> dict[str, Any]: ...
def release_memory() -> int: ...
def validate(
    vertices: np.ndarray,
    triangles: np.ndarray,
    constraint_edges: np.ndarray,
    n_input: int,
    segments: np.ndarray,
    duplicate_of: np.ndarray,
) -> dict[str, Any]: ...
def merge_close(xy: np.ndarray, tol: float) -> np.ndarray: ...
def crowded(xy: np.ndarray, tol: float) -> np.ndarray: ...
def nearest_within(ref_xy: np.ndarray, query_xy: np.ndarray, tol: float) -> np.ndarray: ...
def triangle_regions(triangles: np.ndarray, barrier_edges: np.ndarray) -> np.ndarray: ...
def interpolate(
    vertices: np.ndarray,
    triangles: np.ndarray,
    z: np.ndarray,
    queries: np.ndarray,
    outside: str = "nan",
) -> tuple[np.ndarray, np.ndarray]: ...
def delaunay_values(points: np.ndarray, z: np.ndarray, queries: np.ndarray) -> np.ndarray: ...
def quality_summary(
    vertices: np.ndarray, triangles: np.ndarray
) -> tuple[int, float, float, float, float] | None: ...
def grid_tin(
    vertices: np.ndarray,
    triangles: np.ndarray,
    z: np.ndarray,
    measured: np.ndarray,
    x0: float,
    y_top: float,
    cell: float,
    nx: int,
    ny: int,
    threads: int = 0,
    bands: list[str] = ...,
    model: tuple[float, float, float, float, float] | None = None,
    vertex_uncertainty: np.ndarray | None = None,
    max_distance: float | None = None,
) -> dict[str, np.ndarray]: ...
def gpkg_fill(
    path: str,
    vertices: np.ndarray,
    z: np.ndarray,
    layers: list[
        tuple[str, str, np.ndarray | None, list[tuple[str, np.ndarray, list[str] | None]]]
    ],
) -> list[tuple[int, float, float]]: ...
def contour_lines(
    vertices: np.ndarray,
    triangles: np.ndarray,
    values: np.ndarray,
    levels: np.ndarray,
) -> dict[str, Any]: ...
def depth_areas(
    vertices: np.ndarray,
    triangles: np.ndarray,
    values: np.ndarray,
    levels: np.ndarray,
) -> dict[str, Any]: ...
