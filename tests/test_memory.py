"""The engine keeps freed large blocks for its next call; ``release_memory`` hands them
back, and neither changes a result."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import tin_refine


def survey(n: int = 30_000, seed: int = 4) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    points = rng.uniform(0.0, 1000.0, (n, 2))
    segments = np.arange(0, 400, dtype=np.int64).reshape(-1, 2)
    return points, segments


def arrays(tin: tin_refine.Tin) -> tuple[np.ndarray, ...]:
    return (tin.vertices.copy(), tin.triangles.copy(), tin.constraint_edges.copy())


def test_kept_memory_is_handed_back_and_results_do_not_depend_on_it() -> None:
    points, segments = survey()
    tin_refine.release_memory()
    first = arrays(tin_refine.conforming_delaunay(points, segments))
    # The call's large arrays (30 000 points: triangles of 1.4 MB) are kept, not unmapped.
    kept = tin_refine.release_memory()
    if sys.platform.startswith("linux"):
        assert kept >= first[1].nbytes
    assert tin_refine.release_memory() == 0
    # From fresh memory, from reused memory, and reused again: the same bytes.
    for _ in range(3):
        again = arrays(tin_refine.conforming_delaunay(points, segments))
        for a, b in zip(first, again):
            assert a.dtype == b.dtype and np.array_equal(a, b)


def test_reused_memory_never_leaks_into_a_result() -> None:
    # A large call leaves dirty blocks; a smaller one gets them split and must still see
    # exactly what it computed.
    big, big_segments = survey(60_000, seed=5)
    tin_refine.conforming_delaunay(big, big_segments)
    points, segments = survey(20_000, seed=6)
    tin = tin_refine.conforming_delaunay(points, segments)
    tin_refine.release_memory()
    fresh = tin_refine.conforming_delaunay(points, segments)
    assert np.array_equal(tin.triangles, fresh.triangles)
    assert np.array_equal(tin.vertices, fresh.vertices)
    assert tin_refine.validate(tin, points, segments).is_valid


@pytest.mark.parametrize("n", [1_000, 100_000])
def test_arrays_outlive_the_call_and_a_release(n: int) -> None:
    points, segments = survey(n, seed=7)
    tin = tin_refine.conforming_delaunay(points, segments)
    saved = arrays(tin)
    tin_refine.release_memory()
    # Live arrays are never handed back: reading them after a release is safe.
    for a, b in zip(saved, arrays(tin)):
        assert np.array_equal(a, b)
