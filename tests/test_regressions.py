"""Regression inputs found by the property tests (hypothesis), kept as fixed cases.

The engine runs in the suite's worker process (support.triangulate), so an engine that
does not terminate fails the test after a generous limit (a liveness guard, not a timing
assertion) instead of hanging the suite."""

from __future__ import annotations

import numpy as np
import pytest
import support
from support import assert_valid, triangulate

import tin_refine

# Lattice cells (i, j) of the sapidis case below, times 100/9 (row 0 of the 20 is cell (5, 0)).
_LATTICE_100_9 = [
    (5, 0), (0, 0), (2, 3), (0, 0), (0, 0), (0, 0), (3, 4), (4, 3), (5, 0), (0, 0),
    (0, 0), (0, 0), (0, 0), (1, 8), (0, 0), (0, 0), (4, 5), (0, 0), (2, 3), (0, 0),
]  # fmt: skip

# Lattice cells of the second ulps-apart fan below, times 100/9.
_LATTICE_FAN = [
    (0, 0), (0, 1), (0, 2), (0, 4), (0, 6), (0, 7), (3, 3), (6, 6), (0, 3), (0, 8), (2, 4),
    (0, 5), (0, 9), (1, 0), (1, 1), (1, 2), (1, 3), (1, 4), (1, 5), (1, 6), (1, 7), (1, 8),
    (1, 9), (2, 0), (2, 1), (2, 2), (2, 3), (2, 5), (2, 6), (2, 7), (3, 0),
]  # fmt: skip

# Rows of the both-ends case below other than (0, 0).
_FAN_BOTH_ENDS = {5: [0.0, 0.0091553], 12: [43.75, 100.0], 20: [0.0, 100.0], 21: [40.625, 100.0]}

# Rows of the UTM case below other than (500000, 5000000) (28 rows, most of them duplicates).
_UTM_ROWS = {
    9: [500000.075, 5000000.000000007],
    14: [500000.0625, 5000000.0],
    25: [500000.05, 5000000.0],
    26: [500000.0, 5000000.1],
}

CASES: dict[str, tuple[list[list[float]], list[list[int]]]] = {
    # Segment 0-3 crosses 2-4 one ulp before its endpoint 3 (which lies 1e-14 off 2-4):
    # the crossing vertex lands 1 ulp from input point 3.  The exact checker accepts the
    # mesh; tin_refine.validate reported segment 0 uncovered (found by the Debian leg).
    "crossing_one_ulp_from_endpoint": (
        [
            [66.66666666666666, 100.0],
            [0.0, 0.0],
            [0.0, 100.0],
            [33.33333333333333, 66.66666666666666],
            [55.55555555555556, 44.44444444444444],
        ],
        [[0, 3], [2, 4]],
    ),
    # etcm did not terminate on this input (tin_refine 0.1.0 as of the first test run)
    "km_lattice_noncrossing": (
        [
            [-200000.0, 211111.11111111112],
            [-222222.22222222225, 244444.44444444444],
            [-200000.0, 288888.8888888889],
            [-200000.0, 266666.6666666666],
            [-222222.22222222225, 288888.8888888889],
            [-244444.44444444444, 222222.22222222222],
            [-233333.33333333334, 277777.77777777775],
            [-266666.6666666667, 277777.77777777775],
            [-288888.8888888889, 255555.55555555556],
            [-233333.33333333334, 266666.6666666666],
            [-200000.0, 300000.0],
            [-222222.22222222225, 300000.0],
            [-255555.55555555556, 211111.11111111112],
            [-244444.44444444444, 255555.55555555556],
            [-222222.22222222225, 255555.55555555556],
            [-244444.44444444444, 211111.11111111112],
            [-222222.22222222225, 211111.11111111112],
            [-300000.0, 244444.44444444444],
            [-244444.44444444444, 200000.0],
            [-277777.77777777775, 266666.6666666666],
            [-255555.55555555556, 266666.6666666666],
        ],
        [[3, 12], [12, 19], [20, 11], [3, 9], [13, 3], [4, 13], [12, 15]],
    ),
    # etcm did not terminate on this input (tin_refine 0.1.0 as of the first test run)
    "small_lattice_crossing": (
        [
            [0.0044444444444444444, 0.0],
            [0.005555555555555556, 0.006666666666666666],
            [0.008888888888888889, 0.0022222222222222222],
            [0.01, 0.0011111111111111111],
            [0.006666666666666666, 0.0044444444444444444],
            [0.0022222222222222222, 0.01],
            [0.01, 0.0],
            [0.0077777777777777776, 0.003333333333333333],
            [0.0044444444444444444, 0.005555555555555556],
            [0.0011111111111111111, 0.008888888888888889],
            [0.005555555555555556, 0.0044444444444444444],
            [0.0011111111111111111, 0.0077777777777777776],
            [0.005555555555555556, 0.0],
            [0.0022222222222222222, 0.008888888888888889],
            [0.003333333333333333, 0.0044444444444444444],
            [0.008888888888888889, 0.0022222222222222222],
        ],
        [[12, 3], [6, 12], [8, 6], [7, 12], [2, 15], [0, 0], [15, 14], [1, 4], [5, 4], [0, 5]],
    ),
    # Random profile, sapidis (every method affected): 0-13 and 2-16 both pass through
    # (3, 4) * 100/9 (row 6), where 6-7 ends; in floats row 6 is a few ulps off both lines.
    # Their rounded crossing became a new vertex one ulp from row 6 and the chain of 0-13
    # stepped back between the two (noding now snaps crossings onto input points too).
    "crossing_one_ulp_from_third_segment_end": (
        [[v * (100.0 / 9.0) for v in ij] for ij in _LATTICE_100_9],
        [[0, 13], [2, 16], [6, 7]],
    ),
    # Random profile, etcm: 0-9 and 0-14 leave row 0 at 1e-7 rad, row 25 lies exactly on
    # 0-14, 14-26 crosses 0-9 next to 14. The engine's chain of 0-14 is 0-25-14; the exact
    # checker had taken a path along 0-9's vertices (within its tolerance of 0-14) past 25.
    "utm_nearly_collinear_point_on_segment": (
        [_UTM_ROWS.get(i, [500000.0, 5000000.0]) for i in range(28)],
        [[0, 9], [0, 14], [14, 26]],
    ),
    # CI profile, etcm ran out of budget: 1-10 and 1-13 leave row 1 a few ulps apart (to
    # (100, 33.33...) and (33.33..., 11.11...)), a "fan" whose shared shells then chased
    # each other by ulps; such fans are now cut by shell bisection.
    "fan_rays_ulps_apart": (
        [
            [v * (100.0 / 9.0) for v in ij]
            for ij in [(0, 1), (0, 0), (1, 0), *[(0, 0)] * 7, (9, 3), (0, 0), (2, 0), (3, 1)]
        ],
        [[1, 10], [1, 13], [2, 10]],
    ),
    # CI profile, etcm and bisect ran out of budget: 8-7 and 8-10 leave (0, 3) * 100/9
    # towards (6, 6) and (2, 4), both at slope 1/2 up to a few ulps, among lattice points.
    "fan_rays_ulps_apart_in_a_lattice": (
        [[v * (100.0 / 9.0) for v in ij] for ij in _LATTICE_FAN],
        [[7, 8], [8, 10]],
    ),
    # Debian leg, etcm ran out of budget: 0-12 and 0-21 form a 1.5° fan at row 0 while 5-21
    # meets 0-21 at 0.002° at row 21, so 0-21 is a small-angle ray at both ends.
    "ray_with_apexes_at_both_ends": (
        [_FAN_BOTH_ENDS.get(i, [0.0, 0.0]) for i in range(22)],
        [[0, 12], [0, 21], [5, 21]],
    ),
    # Thorough profile, etcm and bisect ran out of budget: row 2, (6, 5) * 100/9, lies
    # 2e-15 (a tenth of an ulp) off segment 5-6 from (3, 1) * 100/9 to (100, 100), and
    # 2-5 and 2-6 run along it: a sliver of three segments. Row 2 is now a near touch of
    # 5-6, which is split there (and then repeats the other two).
    "segment_one_ulp_past_the_vertex_of_two_others": (
        [
            [0.0, 0.0],
            [0.0, 0.0],
            [200 / 3, 500 / 9],
            [0.0, 0.0],
            [0.0, 0.0],
            [100 / 3, 100 / 9],
            [100.0, 100.0],
            [100 / 3, 0.0],
        ],
        [[2, 5], [2, 6], [5, 6]],
    ),
    # Thorough profile, sapidis: segment 2-4 runs exactly through row 1, and after the
    # split there the head triangle's circle of piece 1-4 passes within an ulp of row 4.
    # The cut landed 1 ulp from row 4, and the chain of 2-4 no longer covered the segment.
    # A cut that close to the far end now takes the midpoint.
    "sapidis_cut_one_ulp_from_the_far_end": (
        [
            [0.0, 0.0],
            [400 / 9, 500 / 9],
            [100 / 3, 800 / 9],
            [400 / 9, 200 / 9],
            [500 / 9, 200 / 9],
            [500 / 9, 500 / 9],
        ],
        [[0, 1], [2, 4]],
    ),
    # Thorough profile, every method but bisect: at UTM coordinates segment 2-6 runs
    # exactly through row 4, which is not a neighbour of either end. Refinement's cuts
    # round off the segment's line, so no later piece ran exactly through row 4: the chain
    # passed it 5 ulps away. Vertices on segments are now found before refinement
    # (`split_units_by_grid`).
    "utm_segment_exactly_through_a_far_vertex": (
        [
            [float.fromhex(x), float.fromhex(y)]
            for x, y in [
                ("0x1.e848000000000p+18", "0x1.312d000000000p+22"),
                ("0x1.e84802d82d82ep+18", "0x1.312d000000000p+22"),
                ("0x1.e848066666666p+18", "0x1.312d0016c16c1p+22"),
                ("0x1.e84800b60b60bp+18", "0x1.312d0038e38e4p+22"),
                ("0x1.e848044444444p+18", "0x1.312d002222222p+22"),
                ("0x1.e84804fa4fa50p+18", "0x1.312d002222222p+22"),
                ("0x1.e848000000000p+18", "0x1.312d0038e38e4p+22"),
            ]
        ],
        [[2, 6]],
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_regression_case(method: str, case: str) -> None:
    pts = np.array(CASES[case][0], dtype=np.float64)
    segs = np.array(CASES[case][1], dtype=np.int64)
    try:
        tin = triangulate(pts, segs, method, max_steiner=5_000, timeout=30.0)
    except tin_refine.SteinerBudgetError:
        assert method != "etcm" and support.near_degenerate(pts, segs), "budget exceeded"
        return
    assert_valid(tin, pts, segs)
