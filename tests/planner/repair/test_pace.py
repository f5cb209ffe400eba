"""planner.repair.pace: the contract v1.1 pace cap on the path parameter, by hand."""

import numpy as np
import pytest

from coordmotion.limits.tolerances import PACE_MAX
from coordmotion.planner.repair.pace import pace_cap, pace_use, raw_speeds, speed_caps


def test_raw_speeds_are_chords_per_raw_second():
    grid = np.array([0.0, 0.5, 1.5])
    a = np.array([[0.0, 0, 0], [3.0, 4, 0], [3.0, 4, 0]])       # 5 mm in 0.5 s, then at rest
    b = np.array([[0.0, 0, 0], [0.0, 0, 1], [0.0, 0, 3]])       # 1 mm in 0.5 s, 2 mm in 1 s
    np.testing.assert_allclose(raw_speeds([a, b], grid), [[10.0, 2.0], [0.0, 2.0]])


@pytest.mark.parametrize("speeds, expected", [
    ([100.0, 100.0], 3.0),     # A raw 100 under its 300 mm/s: A may go 3x; B (500) 5x: A binds
    ([100.0, 600.0], 1.0),     # B faster than programmed: its raw speed is its cap, raw pace
    ([0.0, 250.0], 2.0),       # A at rest bounds nothing: B's 500 / 250
    ([0.0, 0.0], PACE_MAX),    # nothing moves: only the joint limits bound s (capped)
])
def test_pace_cap_by_hand(speeds, expected):
    assert pace_cap(np.array([speeds]), [300.0, 500.0])[0] == pytest.approx(expected)


def test_the_tcp_at_its_cap_uses_it_fully():
    # A moves 0.3 mm per 1 ms row (300 mm/s) on a path whose raw speed there was 100 mm/s:
    # its cap is max(300, 100) = 300, so its use is 1; B at rest uses nothing
    rows = 8
    a = np.column_stack([0.3 * np.arange(rows), np.zeros(rows), np.zeros(rows)])
    b = np.zeros((rows, 3))
    grid = np.array([0.0, 1.0])
    use = pace_use([a, b], 0.001, np.full(rows, 0.5), grid, np.array([[100.0, 0.0]]), [300.0, 500.0])
    np.testing.assert_allclose(use[1:], 1.0)
    assert use[0] == 0.0
    np.testing.assert_allclose(speed_caps(np.array([[100.0, 700.0]]), [300.0, 500.0]), [[300.0, 700.0]])
