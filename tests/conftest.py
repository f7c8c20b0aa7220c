"""pytest configuration and fixtures for the tin_refine test-suite."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

# The suite runs with --import-mode=importlib, which does not put tests/ on sys.path; the
# helper modules (exact.py, support.py) are imported by name.
sys.path.insert(0, str(Path(__file__).resolve().parent))

_SUPPRESS = [HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large]
settings.register_profile(
    "default", max_examples=40, deadline=None, suppress_health_check=_SUPPRESS
)
# CI: the same examples every run (reproducible), a few more of them.
settings.register_profile(
    "ci",
    max_examples=60,
    deadline=None,
    derandomize=True,
    print_blob=True,
    suppress_health_check=_SUPPRESS,
)
settings.register_profile(
    "thorough", max_examples=600, deadline=None, suppress_health_check=_SUPPRESS
)
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "default")
settings.load_profile(PROFILE)


def pytest_report_header(config: pytest.Config) -> list[str]:
    lines = [f"numpy {np.__version__} from {Path(np.__file__).parent}"]
    try:
        import tin_refine

        lines.append(f"tin_refine from {Path(tin_refine.__file__).parent}")
    except Exception as exc:  # noqa: BLE001 - only a report header
        lines.append(f"tin_refine NOT importable: {exc!r}")
    lines.append(f"hypothesis profile: {PROFILE}")
    return lines


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    mod = sys.modules.get("support")
    if mod is not None:
        mod._WORKER.stop()


@pytest.fixture(params=["etcm", "sapidis", "bisect"])
def method(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240611)


@pytest.fixture
def random_pslg() -> tuple[Any, Any]:
    """120 random points in a 100 x 100 square and ~25 non-crossing segments between them."""
    import support

    r = np.random.default_rng(11)
    pts = r.uniform(0.0, 100.0, size=(120, 2))
    pairs = [(int(a), int(b)) for a, b in r.integers(0, len(pts), size=(200, 2))]
    pairs = [(a, b) for a, b in pairs if np.hypot(*(pts[a] - pts[b])) < 35.0]
    segs = support.noncrossing_subset(pts, pairs)
    return pts, segs


@pytest.fixture
def crossing_pslg() -> tuple[Any, Any]:
    """80 random points and 20 random segments, many of which cross."""
    r = np.random.default_rng(12)
    pts = r.uniform(0.0, 100.0, size=(80, 2))
    segs = r.integers(0, len(pts), size=(20, 2)).astype(np.int64)
    segs = segs[segs[:, 0] != segs[:, 1]]
    return pts, segs
