"""tin-refine: conforming Delaunay TINs of underwater terrain (ETCM, exact predicates).

>>> import numpy as np, tin_refine
>>> pts = np.array([[0, 0], [10, 0], [10, 10], [0, 10], [5, 1], [5, 9]], dtype=float)
>>> tin = tin_refine.conforming_delaunay(pts, [[4, 5]])
>>> bool(tin_refine.validate(tin, pts, [[4, 5]]).is_valid)
True
"""

from __future__ import annotations

from ._core import __version__
from .api import conforming_delaunay, delaunay, release_memory
from .errors import (
    Cancelled,
    ConformityError,
    InputError,
    SteinerBudgetError,
    TimeLimitError,
    TinRefineError,
    ValidationError,
)
from .model import Tin
from .quality import quality
from .validation import ValidationReport, validate

__all__ = [
    "Cancelled",
    "ConformityError",
    "InputError",
    "SteinerBudgetError",
    "TimeLimitError",
    "Tin",
    "TinRefineError",
    "ValidationError",
    "ValidationReport",
    "__version__",
    "conforming_delaunay",
    "delaunay",
    "quality",
    "release_memory",
    "validate",
]
