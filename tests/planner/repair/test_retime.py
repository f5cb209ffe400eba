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
    # The reference (finite differences on the samples) assumes nothing between the samples; a
    # program through them bends over the corner's pieces up to twice the second difference, and
    # crosses each vertex slower than the reference: several per cent more on this path, which is
    # nothing but three full stops.
    hand = 0.3 + 0.25 + 0.4 + 0.25 + np.hypot(0.3, 0.2) + 100 * 0.3 / np.hypot(0.3, 0.2) / 400
    assert hand * (1 - 1e-3) <= ref <= hand * 1.1
    tol = 0.10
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


@pytest.mark.parametrize("seed", [5, 17])
def test_the_reference_is_the_textbook_optimum_of_the_samples(seed):
    """The report's optimum is the figure the evaluation's independent schedule gives
    (tests/first_principles.py, written from the textbook): the same number to round-off on a
    path with a robot stopping mid-way, a settling tail and a pace cap per raw piece."""
    from tests.first_principles import phase_plane_optimum

    path, grid = synthetic(seed, duration=4.0, speed=4.0)
    pace = np.random.default_rng(seed).uniform(1.0, 50.0, grid.size - 1)
    at_samples = np.minimum(np.r_[pace[:1], pace], np.r_[pace, pace[-1:]])
    textbook = phase_plane_optimum(path, grid, VEL * 0.2, ACC * 0.2, at_samples)
    assert math.isfinite(textbook)
    assert optimal_duration(path, grid, VEL * 0.2, ACC * 0.2, pace=pace) == pytest.approx(textbook, rel=1e-9)
    timed = retime(path, grid, VEL * 0.2, ACC * 0.2, 0.001, pace=pace)
    assert_program(timed, path, grid, VEL * 0.2, ACC * 0.2, 0.001, pace=50.0)
    assert 0.99 * textbook <= timed.duration_s <= 1.10 * textbook + 0.001


def test_the_report_optimum_of_a_programs_own_path_is_the_textbook_one_on_its_rows():
    """own_path_duration (the report's reference) against the textbook phase-plane written out
    here on the same samples: moving rows by the plain loop, joint arc length, resampled at the
    median row spacing, the pace cap at each sample cap / |dp/ds| (the larger of the chords beside
    it); the same number to round-off."""
    from coordmotion.planner.repair.optimal import moving_rows, own_path_duration
    from tests.first_principles import phase_plane_optimum

    path, grid = synthetic(9, duration=3.0, speed=4.0)
    timed = retime(path, grid, VEL * 0.2, ACC * 0.2, 0.002, pace=20.0)
    rows = timed.joints_deg
    keep = [0]
    for i in range(1, rows.shape[0]):
        if np.abs(rows[i] - rows[keep[-1]]).max() > 1e-9:
            keep.append(i)
    assert np.array_equal(moving_rows(rows), keep)
    tcps = [rows[:, 0:3] * 10.0, rows[:, 4:7] * 7.0]           # any two point paths along the rows
    caps = np.column_stack([np.full(rows.shape[0], 50.0), np.linspace(30.0, 90.0, rows.shape[0])])
    q_rows = rows[keep]
    s_rows = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(q_rows, axis=0), axis=1))]
    # resampled linearly at the median row spacing (as the evaluation does)
    n = max(3, int(math.ceil(s_rows[-1] / float(np.median(np.diff(s_rows))))) + 1)
    s = np.linspace(0.0, s_rows[-1], n)
    q = np.column_stack([np.interp(s, s_rows, q_rows[:, j]) for j in range(8)])
    pace = np.full(s.size, np.inf)
    for k, p in enumerate(tcps):
        at = np.column_stack([np.interp(s, s_rows, p[keep, j]) for j in range(3)])
        chord = np.linalg.norm(np.diff(at, axis=0), axis=1) / np.diff(s)
        per_s = np.maximum(np.r_[chord[:1], chord], np.r_[chord, chord[-1:]])
        with np.errstate(divide="ignore"):
            pace = np.minimum(pace, np.where(per_s > 0, np.interp(s, s_rows, caps[keep, k]) / per_s, np.inf))
    textbook = phase_plane_optimum(q, s, VEL * 0.2, ACC * 0.2, pace)
    assert math.isfinite(textbook)
    assert own_path_duration(rows, tcps, caps, VEL * 0.2, ACC * 0.2) == pytest.approx(textbook, rel=1e-9)


@pytest.mark.slow
def test_the_report_optimum_of_a_program_creeping_from_rest_is_finite(tmp_path):
    """A corpus cell (benchmarks/corpus.py, seed 11, plain-1ms #2) whose program's rows near rest
    lie a hair apart: their second differences made the reference's speed cap 0 there (the
    report's optimum was null); resampled at the median spacing it is finite, at most the
    program's duration and close to it (this cell's timing is within 0.2 % of the evaluation's)."""
    import json

    from benchmarks.corpus import draw_cell
    from coordmotion import cli
    from tests.helpers import without_extra_files

    path = tmp_path / "creep.toml"
    path.write_text(draw_cell(11, "plain-1ms", 2).text, encoding="utf-8")
    with without_extra_files():
        assert cli.main(["plan", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    report = json.loads((tmp_path / "out" / "report.json").read_text(encoding="utf-8"))
    (timing,) = [r for r in report["repairs"] if r["kind"] == "retime"]
    assert timing["optimal_duration_s"] is not None and timing["ratio_to_optimal"] is not None
    assert 1.0 <= timing["ratio_to_optimal"] <= 1.05
