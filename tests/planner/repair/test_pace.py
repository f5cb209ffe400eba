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


def test_a_row_is_measured_against_the_largest_cap_of_the_stretch_it_covers():
    # raw pieces of 1 s: A's raw speed 300 on the first, 100 on the second (programmed 50): a row
    # from s = 0.5 to s = 1.5 moving 0.25 mm in 1 ms (250 mm/s, the mean over the row) uses 250 / 300
    # of the cap it passed, not 250 / 100 of the cap where it ends
    grid = np.array([0.0, 1.0, 2.0])
    a = np.array([[0.0, 0, 0], [0.25, 0, 0]])
    b = np.zeros((2, 3))
    raw = np.array([[300.0, 0.0], [100.0, 0.0]])
    use = pace_use([a, b], 0.001, np.array([0.5, 1.5]), grid, raw, [50.0, 50.0])
    np.testing.assert_allclose(use, [0.0, 250.0 / 300.0])
    # a row inside the second piece: its own cap, 100
    use = pace_use([a, b], 0.001, np.array([1.2, 1.5]), grid, raw, [50.0, 50.0])
    np.testing.assert_allclose(use, [0.0, 2.5])


@pytest.mark.parametrize("path, raw, expected", [
    ([200.0, 100.0], [100.0, 100.0], 0.5),   # the bent path twice as fast as the raw one (100 = programmed): half the pace
    ([50.0, 50.0], [100.0, 100.0], 2.0),     # a bend slower than the raw run: up to the programmed speed
    ([400.0, 100.0], [300.0, 100.0], 0.75),  # A raw 300 over its 100 programmed: 300 of the bent 400
    ([0.0, 100.0], [100.0, 100.0], 1.0),     # A's bent path at rest there: B alone bounds
    ([50.0, 0.0], [0.0, 0.0], 2.0),          # A held still by the raw run but moved by the bend: its programmed 100
])
def test_pace_cap_on_a_replanned_path_by_hand(path, raw, expected):
    # per robot max(programmed, raw at the same s) / the bent path's own speed, programmed 100 each
    got = pace_cap(np.array([path]), [100.0, 100.0], np.array([raw]))[0]
    assert got == pytest.approx(expected)


def test_on_a_kept_path_the_cap_is_the_same_float_as_max_one_and_programmed_over_raw():
    rng = np.random.default_rng(3)
    speeds = rng.uniform(0.0, 400.0, (500, 2))
    speeds[::7, 0] = 0.0
    v = [150.0, 220.0]
    with np.errstate(divide="ignore"):
        want = np.minimum(np.maximum(1.0, np.where(speeds > 0, np.array(v) / speeds, np.inf)).min(axis=1), PACE_MAX)
    assert np.array_equal(pace_cap(speeds, v), want)
    assert np.array_equal(pace_cap(speeds, v, speeds.copy()), want)


def test_pace_lowered_lowers_only_the_pieces_a_row_over_its_cap_covers():
    from coordmotion.limits.tolerances import PACE_ROW_SLACK
    from coordmotion.planner.repair.pace import pace_lowered

    grid = np.arange(6.0)                      # 5 raw pieces of 1 s
    pace = np.full(5, 2.0)
    path_s = np.array([0.0, 0.5, 1.5, 3.5, 4.5])  # row 3 covers pieces 1..3, row 4 pieces 3..4
    use = np.array([0.5, 1.0, 1.0 + PACE_ROW_SLACK / 2, 1.01, 0.9])  # only row 3 is over its slack
    got = pace_lowered(pace, use, path_s, grid)
    want = np.array([2.0, 2.0 * (1 - PACE_ROW_SLACK) / 1.01, 2.0 * (1 - PACE_ROW_SLACK) / 1.01,
                     2.0 * (1 - PACE_ROW_SLACK) / 1.01, 2.0])
    assert np.allclose(got, want, rtol=0, atol=1e-15)
    assert pace_lowered(pace, np.minimum(use, 1.0), path_s, grid) is pace  # nothing over: unchanged
