"""Tests of planner.repair.retime: an independent finite-difference checker, hand-derived durations,
and the phase-plane reference. Expected numbers come from formulas, never from the code."""

import math

import numpy as np
import pytest

from coordmotion.planner.repair.retime import optimal_duration, retime
from tests.helpers import ACC, VEL, assert_program, corner_path, fd, line, synthetic

# --- the checker itself must be able to fail --------------------------------------------------

def test_checker_sees_a_step():
    rows = np.zeros((5, 8))
    rows[2:, 0] = 1.0  # 1 deg in one 1 ms period: 1000 deg/s
    v, a, j = fd(rows, 0.001)
    assert np.abs(v).max() == pytest.approx(1000.0)
    assert np.abs(a).max() == pytest.approx(1e6)


# --- hand-derivable durations ----------------------------------------------------------------

@pytest.mark.parametrize("length, v, a", [(50.0, 20.0, 40.0), (4.0, 20.0, 40.0)])
def test_line_bang_coast_bang(length, v, a):
    dt = 0.001
    path, grid = line(length, duration=0.2)  # raw speed far above v: pace never binds
    vel = np.full(8, 1e3); vel[0] = v
    acc = np.full(8, 1e3); acc[0] = a
    res = retime(path, grid, vel, acc, dt, pace=1e3)
    assert_program(res, path, grid, vel, acc, dt, pace=1e3)
    if length >= v * v / a:
        expected = length / v + v / a        # 50/20 + 20/40 = 3.0 s
    else:
        expected = 2 * math.sqrt(length / a)  # 2 sqrt(4/40) = 0.632 s
    assert res.duration_s == pytest.approx(expected, abs=0.01 * expected + 2 * dt)
    assert res.duration_s >= expected - dt
    assert optimal_duration(path, grid, vel, acc, pace=1e3) == pytest.approx(expected, rel=0.01)


def test_line_binding_pace_takes_raw_time():
    dt = 0.001
    path, grid = line(10.0, duration=5.0)  # raw speed 2 deg/s, limits far away
    res = retime(path, grid, VEL, ACC, dt, pace=1.0)
    assert_program(res, path, grid, VEL, ACC, dt)
    # accelerating 0 -> 2 deg/s at 400 deg/s^2 costs 2/400 s: raw time + 0.005 s
    assert res.duration_s == pytest.approx(5.0 + 2 / 400, abs=3 * dt)


# --- against the phase-plane reference --------------------------------------------------------

@pytest.mark.parametrize("dt", [0.001, 0.004])
def test_corners_near_optimal(dt):
    path, grid = corner_path()
    res = retime(path, grid, VEL, ACC, dt)
    assert_program(res, path, grid, VEL, ACC, dt)
    ref = optimal_duration(path, grid, VEL, ACC)
    # Each vertex is a full stop; rest to rest per leg at 100 deg/s raw pace and 400 deg/s^2
    # on the leading joint: 0.3 + 100/400, 0.4 + 100/400, 0.3606 + 83.2/400 -> 1.768 s. The
    # sampled corners are rounded over one raw sample, crossed slowly: a few per cent more.
    hand = 0.3 + 0.25 + 0.4 + 0.25 + np.hypot(0.3, 0.2) + 100 * 0.3 / np.hypot(0.3, 0.2) / 400
    assert hand * (1 - 1e-3) <= ref <= hand * 1.1
    tol = 0.03 if dt == 0.001 else 0.05
    assert ref * (1 - 1e-3) <= res.duration_s <= ref * (1 + tol) + dt


@pytest.mark.parametrize("dt", [0.001, 0.004])
def test_velocity_binding_mid_way(dt):
    # joint 1 follows a sine whose peak raw speed 2*pi*A*f = 251 deg/s is twice its limit 130
    grid = 0.001 * np.arange(4001)
    path = np.zeros((grid.size, 8))
    path[:, 0] = 40 * (1 - np.cos(2 * np.pi * grid / 4.0)) * 0 + 40 * np.sin(2 * np.pi * grid)
    path[:, 5] = 0.5 * path[:, 0]
    res = retime(path, grid, VEL, ACC, dt)
    assert_program(res, path, grid, VEL, ACC, dt)
    ref = optimal_duration(path, grid, VEL, ACC)
    assert ref > grid[-1] * 1.2  # limits really bind
    tol = 0.03 if dt == 0.001 else 0.05
    assert ref * (1 - 1e-3) <= res.duration_s <= ref * (1 + tol) + dt


@pytest.mark.parametrize("seed, speed", [(1, 1.0), (2, 1.0), (3, 8.0)])
def test_synthetic_cell_like(seed, speed):
    dt = 0.001
    path, grid = synthetic(seed, speed=speed)
    vel, acc = VEL * 0.1, ACC * 0.1
    res = retime(path, grid, vel, acc, dt)
    assert_program(res, path, grid, vel, acc, dt)
    ref = optimal_duration(path, grid, vel, acc)
    assert ref >= grid[-1]  # the pace cap: never faster than raw
    assert res.duration_s <= ref * 1.03 + dt
    print(f"seed {seed} speed {speed}: retime/optimal = {res.duration_s / ref:.4f}")


def test_limit_scale_slows_down():
    path, grid = corner_path()
    fast = retime(path, grid, VEL, ACC, 0.001)
    slow = retime(path, grid, VEL, ACC, 0.001, limit_scale=0.5)
    assert_program(slow, path, grid, VEL * 0.5, ACC * 0.5, 0.001)
    # at half limits 65 deg/s binds below the 100 deg/s pace: rest to rest L/65 + 65/200 per
    # leg, the leading joint moving 30, 40 and 30 deg -> 2.514 s before the corner costs
    hand = (30 + 40 + 30) / 65 + 3 * 65 / 200
    assert slow.duration_s >= hand > fast.duration_s * 1.3


# --- degenerate input -------------------------------------------------------------------------

def test_zero_length_path_is_one_row():
    path = np.tile(np.arange(8.0), (10, 1))
    res = retime(path, 0.001 * np.arange(10), VEL, ACC, 0.001)
    assert res.status == "ok" and res.joints_deg.shape == (1, 8) and res.duration_s == 0.0
    np.testing.assert_array_equal(res.joints_deg[0], path[0])


@pytest.mark.parametrize("kwargs, word", [
    (dict(path_deg=np.zeros((5, 7))), "path_deg"),
    (dict(path_deg=np.zeros((1, 8)), grid_s=np.zeros(1)), "N >= 2"),
    (dict(grid_s=np.zeros(5)), "grid_s"),
    (dict(velocity_deg_s=np.r_[VEL[:7], 0.0]), "velocity_deg_s"),
    (dict(acceleration_deg_s2=ACC[:4]), "acceleration_deg_s2"),
    (dict(sample_time_s=0.0), "sample_time_s"),
    (dict(limit_scale=-1.0), "limit_scale"),
])
def test_bad_input_names_the_value(kwargs, word):
    args = dict(path_deg=np.random.default_rng(0).normal(size=(5, 8)),
                grid_s=0.001 * np.arange(5), velocity_deg_s=VEL, acceleration_deg_s2=ACC,
                sample_time_s=0.001)
    args.update(kwargs)
    with pytest.raises(ValueError, match=word):
        retime(**args)


# -- a smooth path whose acceleration limits bind: two independent optima -----------------

def _smooth_path(seed):
    """Eight joints, each a sine of its own amplitude, frequency and phase, 20 raw s at 10 ms."""
    rng = np.random.default_rng(seed)
    grid = np.linspace(0.0, 20.0, 2001)
    amp, w, phase = rng.uniform(20, 60, 8), rng.uniform(0.2, 0.6, 8), rng.uniform(0, 3, 8)
    return amp * np.sin(w * grid[:, None] + phase), grid


@pytest.mark.parametrize("seed", [3, 11])
def test_smooth_path_is_timed_as_fast_as_toppra_and_the_textbook_optimum(seed):
    """Two routes that share nothing with planner.repair.retime: the textbook phase-plane method on
    finite differences (tests/first_principles.py) and toppra's own TOPP-RA on its own cubic
    spline, with the same limits and no pace cap. The program may lose the solver margin and
    the rounding to whole periods, a percent at most; it must never beat the optimum."""
    import toppra as ta
    import toppra.algorithm as talgo
    import toppra.constraint as tcon

    from tests.first_principles import phase_plane_optimum

    path, grid = _smooth_path(seed)
    res = retime(path, grid, VEL, ACC, 0.001, pace=1e4)
    assert_program(res, path, grid, VEL, ACC, 0.001, pace=1e4)
    textbook = phase_plane_optimum(path, grid, VEL, ACC, np.full(grid.size, 1e4))
    spline = ta.SplineInterpolator(grid, path)
    constraints = [tcon.JointVelocityConstraint(np.column_stack([-VEL, VEL])),
                   tcon.JointAccelerationConstraint(np.column_stack([-ACC, ACC]))]
    solver = talgo.TOPPRA(constraints, spline, gridpoints=grid.copy(), parametrizer="ParametrizeConstAccel")
    toppra_s = solver.compute_trajectory(0.0, 0.0).duration
    assert toppra_s == pytest.approx(textbook, rel=2e-3)  # the two references agree
    assert 0.999 * textbook <= res.duration_s <= 1.01 * textbook, (res.duration_s, textbook, toppra_s)
    assert optimal_duration(path, grid, VEL, ACC, pace=1e4) == pytest.approx(textbook, rel=2e-3)


@pytest.mark.parametrize("n", [2, 3, 5, 200])
def test_path_interpolant_equals_scipys_cubic_hermite_with_the_same_slopes(n):
    """coordmotion.planner.repair.retime's numpy cubic against scipy's CubicHermiteSpline given the slopes the
    docstring states (three-point inside, 0 beside a still piece, PCHIP's at the ends): the same
    coefficients, values and first derivatives to round-off, through every sample."""
    from scipy.interpolate import CubicHermiteSpline, PchipInterpolator

    from coordmotion.planner.repair.retime import pchip_path

    rng = np.random.default_rng(n)
    grid = np.cumsum(rng.uniform(0.1, 1.0, n))
    path = rng.normal(size=(n, 8))
    path[:, 3] = 1.0  # a joint that does not move
    if n > 3:
        path[2, 5] = path[1, 5]  # one still piece inside
    slopes = PchipInterpolator(grid, path, axis=0).derivative()(grid)
    if n > 2:
        h = np.diff(grid)[:, None]
        m = np.diff(path, axis=0) / h
        ml, mr, hl, hr = m[:-1], m[1:], h[:-1], h[1:]
        slopes[1:-1] = np.where((ml == 0) | (mr == 0), 0.0, (hr * ml + hl * mr) / (hl + hr))
    ref = CubicHermiteSpline(grid, path, slopes, axis=0)
    ours = pchip_path(path, grid)
    s = np.linspace(grid[0], grid[-1], 1001)
    scale = 1.0 + np.abs(ref.c).max()
    assert np.abs(ours.c - ref.c).max() <= 1e-12 * scale
    np.testing.assert_allclose(ours(s), ref(s), rtol=0, atol=1e-12)
    np.testing.assert_allclose(ours(s, 1), ref(s, 1), rtol=0, atol=1e-11 * scale)
    np.testing.assert_allclose(ours(grid), path, rtol=0, atol=1e-12)
