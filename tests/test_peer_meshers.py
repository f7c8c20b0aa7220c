"""Other meshers' test inputs through the engine (Triangle's examples, artem-ogre/CDT's,
CGAL's and spade's regression and fuzz cases): each gives a valid mesh for every method,
also rotated by 30 degrees, or a documented input error (fewer than three distinct points,
all collinear, coordinates the exact predicates cannot take).

CDT's and spade's cases are committed (``tests/data/peer_meshers``, with their licences);
Triangle's and CGAL's are read from ``../shared`` beside the clone when it is there. The
full campaign (five transforms) is ``benchmarks/peer_corpus.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import support

import tin_refine

HERE = Path(__file__).resolve().parent / "data" / "peer_meshers"
SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "peer-meshers" / "cases"
# The exact checker runs in Python: above this many vertices validate() alone.
EXACT_UP_TO = 20_000
INPUT_ERRORS = ("collinear", "at least 3 distinct points", "exact predicates need")


def _cases() -> list[Path]:
    committed = sorted(HERE.glob("*.npz"))
    names = {p.name for p in committed}
    shared = sorted(p for p in SHARED.glob("*.npz") if p.name not in names)
    return committed + shared


CASES = _cases()


def _rotated(points: np.ndarray) -> np.ndarray:
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    return points @ np.array([[c, -s], [s, c]]).T


def test_the_committed_corpus_is_there() -> None:
    assert len(list(HERE.glob("cdt_*.npz"))) == 52
    assert len(list(HERE.glob("spade_*.npz"))) == 24


@pytest.mark.parametrize("rotate", [False, True], ids=["as_given", "rotated_30"])
@pytest.mark.parametrize("path", CASES, ids=[p.stem for p in CASES])
def test_peer_input(path: Path, rotate: bool, method: str) -> None:
    data = np.load(path, allow_pickle=False)
    points = np.ascontiguousarray(data["points"], dtype=np.float64)
    segments = np.ascontiguousarray(data["segments"], dtype=np.int64).reshape(-1, 2)
    if rotate:
        points = np.ascontiguousarray(_rotated(points))
    try:
        tin = support.triangulate(points, segments, method, timeout=300.0)
    except ValueError as exc:
        assert any(text in str(exc) for text in INPUT_ERRORS), str(exc)
        return
    except tin_refine.SteinerBudgetError:
        # Only Sapidis' rule may chase without end (by design: it cuts from one end).
        assert method == "sapidis", f"{path.stem}: budget stop"
        return
    support.assert_valid(tin, points, segments, use_exact=len(tin.vertices) <= EXACT_UP_TO)
