from typing import Any

import numpy as np

__version__: str

def conforming_delaunay(
    points: np.ndarray,
    segments: np.ndarray,
    method: str = "etcm",
    max_steiner: int | None = None,
) -> dict[str, Any]: ...
def validate(
    vertices: np.ndarray,
    triangles: np.ndarray,
    constraint_edges: np.ndarray,
    n_input: int,
    segments: np.ndarray,
    duplicate_of: np.ndarray,
) -> dict[str, Any]: ...
