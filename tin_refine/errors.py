"""Exception hierarchy of tin-refine (pyogrio-style: subclasses of the builtins).

Catch ``ValueError`` for any bad input, ``RuntimeError`` for a computation that could not
finish; the subclasses let callers tell the cases apart.
"""

from __future__ import annotations

from typing import Any


class TinRefineError(Exception):
    """Base of every tin-refine error."""


class InputError(TinRefineError, ValueError):
    """The input arrays are malformed; the message names the offending index."""


class SteinerBudgetError(TinRefineError, RuntimeError):
    """Refinement stopped at the Steiner budget before every segment was embedded.

    ``tin`` holds the partial mesh (Delaunay, but not conforming); ``segment`` is the input
    segment being embedded when the budget ran out.
    """

    def __init__(self, message: str, *, tin: Any = None, segment: int | None = None) -> None:
        super().__init__(message)
        self.tin = tin
        self.segment = segment


class ConformityError(TinRefineError, RuntimeError):
    """The engine could not embed a segment as a chain of edges (its final exact check
    failed, or noding did not settle); no mesh is returned. ``segment`` is the input
    segment named in the message."""

    def __init__(self, message: str, *, segment: int | None = None) -> None:
        super().__init__(message)
        self.segment = segment


class TimeLimitError(TinRefineError, TimeoutError):
    """An engine call ran past its ``timeout``; nothing is returned."""


class Cancelled(TinRefineError):
    """The caller's ``cancel`` callback asked for a stop (between a build's stages, or
    during an engine call); nothing is returned."""


class ValidationError(TinRefineError, RuntimeError):
    """A mesh failed the exact checks of :func:`tin_refine.validate`."""

    def __init__(self, message: str, *, report: Any = None) -> None:
        super().__init__(message)
        self.report = report


class SurveyError(InputError):
    """A survey input file is unusable; the message is one line naming the file, the
    layer and, where it applies, the feature: ``"a.gpkg:lines: feature 7: breakline has
    fewer than two vertices"``."""


class OutputError(TinRefineError, OSError):
    """An output cannot be written (exists without ``--overwrite``, is an input, ...)."""
