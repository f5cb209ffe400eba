"""The re-timing's fast forms against their plain forms: the anchored recursion against the
plain loop, block-wise passes against one block, the shared interpolant against a fresh one,
the block-wise re-check against the checker's whole-program differences; and the memory the
two timing stages hold on a long path (tracemalloc, deterministic for numpy's arrays).

Expected values come from the plain forms written out here, or from scipy and limits.checks."""

import math
import tracemalloc

import numpy as np
import pytest

from coordmotion.limits.checks import peak_rates
from coordmotion.planner.repair import grid as grid_mod
from coordmotion.planner.repair import optimal as optimal_mod
from coordmotion.planner.repair import path as path_mod
from coordmotion.planner.repair.path import pchip_path, piece_bounds
from coordmotion.planner.repair.recursion import anchored_recursion
from coordmotion.planner.repair.retime import optimal_duration, path_interpolant, program_peaks, retime
from tests.helpers import ACC, VEL, corner_path, synthetic

# --- the anchored recursion is the plain loop ---------------------------------------------------


def _plain(start, fs, n):
    x = [start]
    for k in range(n):
        x.append(fs(k, x[-1]))
    return np.array(x)


@pytest.mark.parametrize("seed", range(6))
def test_anchored_recursion_equals_the_plain_loop(seed):
    """x_k+1 = min(cap_k+1, a_k x_k + b_k) with runs on the cap, ramps off it, and NaN anchors:
    the same floats as the loop, and the step called only off the anchor."""
    rng = np.random.default_rng(seed)
    n = 400
    cap = rng.uniform(1.0, 2.0, n + 1)
    cap[rng.integers(0, n + 1, 20)] = rng.uniform(0.0, 0.5, 20)   # dips the state ramps out of
    a, b = rng.uniform(0.9, 1.2, n), rng.uniform(-0.1, 0.4, n)

    def f(k, xk):
        v = a[k] * xk + b[k]
        return v if v < cap[k + 1] else float(cap[k + 1])

    anchor = cap.copy()
    anchor[rng.integers(0, n + 1, 10)] = np.nan                   # no known step there
    on_anchor = np.array([f(k, cap[k]) for k in range(n)])
    calls = []
    got = anchored_recursion(0.0, anchor, on_anchor, lambda k, xk: calls.append(k) or f(k, xk))
    want = _plain(0.0, f, n)
    assert np.array_equal(got, want)
    plain_x = want[:-1]
    assert all(not plain_x[k] == anchor[k] for k in calls)        # stepped only off the anchor
    assert len(calls) < n                                          # and not everywhere


def test_anchored_recursion_with_nothing_known_steps_everywhere():
    n = 50
    f = lambda k, xk: 0.5 * xk + k
    calls = []
    got = anchored_recursion(1.0, np.full(n + 1, np.nan), np.zeros(n),
                             lambda k, xk: calls.append(k) or f(k, xk))
    assert np.array_equal(got, _plain(1.0, f, n)) and calls == list(range(n))


# --- block-wise forms are the whole-path forms ----------------------------------------------------


@pytest.fixture(scope="module")
def corner():
    return corner_path()


def test_piece_bounds_enclose_the_sampled_derivatives_and_blocks_change_nothing(corner):
    """Bounds against scipy's Hermite cubic sampled densely inside each piece (an independent
    evaluation): every sample within [lo, hi], the extremes attained to round-off; and the
    bounds of any split of the pieces are the bounds of the whole."""
    from scipy.interpolate import CubicHermiteSpline

    path, grid = corner
    path, grid = path[:300], grid[:300]
    pp = pchip_path(path, grid)
    whole = piece_bounds(pp, 0, pp.n_pieces)
    split = [piece_bounds(pp, lo, hi) for lo, hi in path_mod.blocks(pp.n_pieces, 37)]
    for key, arr in whole.items():
        assert np.array_equal(arr, np.concatenate([part[key] for part in split]))
    ref = CubicHermiteSpline(grid, path, pp.d, axis=0)
    tau = np.linspace(0.0, 1.0, 41)
    s = (grid[:-1, None] + tau * np.diff(grid)[:, None]).ravel()
    d1 = ref(s, 1).reshape(grid.size - 1, tau.size, 8)
    d2 = ref(s, 2).reshape(grid.size - 1, tau.size, 8)
    scale = 1e-9 * (1.0 + np.abs(d1).max())
    assert np.all(d1.min(axis=1) >= whole["d_lo"] - scale) and np.all(d1.max(axis=1) <= whole["d_hi"] + scale)
    assert np.all(d2.min(axis=1) >= whole["dd_lo"] - 1e-6) and np.all(d2.max(axis=1) <= whole["dd_hi"] + 1e-6)
    # P'' is linear on a piece: its bounds are its end values, attained
    assert np.allclose(np.minimum(d2[:, 0], d2[:, -1]), whole["dd_lo"], rtol=1e-9, atol=1e-6)


def test_optimal_duration_in_small_blocks_is_the_same_number(corner, monkeypatch):
    """Blocks of 64 samples for the lines and 16 for the steps (block edges inside the ramps
    at every corner), kept or formed again, give the same float as one block for the path."""
    path, grid = corner
    monkeypatch.setattr(optimal_mod, "_LINE_BLOCK", 1 << 20)
    whole = optimal_duration(path, grid, VEL, ACC)
    monkeypatch.setattr(optimal_mod, "_LINE_BLOCK", 64)
    monkeypatch.setattr(optimal_mod, "_STEP_BLOCK", 16)
    assert optimal_duration(path, grid, VEL, ACC) == whole
    monkeypatch.setattr(optimal_mod, "_KEEP_SAMPLES", 0)           # blocks formed again, not kept
    assert optimal_duration(path, grid, VEL, ACC) == whole
    # each vertex a full stop at 100 deg/s raw pace and 400 deg/s^2: at least 1.768 s
    assert 1.768 <= whole < 1.9


def test_retime_in_small_blocks_and_with_the_bounds_formed_again_is_the_same_program(corner, monkeypatch):
    path, grid = corner
    base = retime(path, grid, VEL, ACC, 0.001)
    monkeypatch.setattr(path_mod, "BLOCK", 50)
    monkeypatch.setattr(grid_mod, "BLOCK", 50)
    monkeypatch.setattr(grid_mod, "_KEEP_PIECES", 10)              # per block, not kept
    other = retime(path, grid, VEL, ACC, 0.001)
    assert base.status == other.status == "ok"
    assert np.array_equal(base.joints_deg, other.joints_deg) and np.array_equal(base.path_s, other.path_s)
    assert base.duration_s == other.duration_s and base.message == other.message


def test_a_shared_interpolant_gives_what_a_fresh_one_gives(corner):
    path, grid = corner
    pp = path_interpolant(path, grid)
    assert optimal_duration(path, grid, VEL, ACC, path=pp) == optimal_duration(path, grid, VEL, ACC)
    a = retime(path, grid, VEL, ACC, 0.001, path=pp)
    b = retime(path, grid, VEL, ACC, 0.001)
    assert np.array_equal(a.joints_deg, b.joints_deg) and a.duration_s == b.duration_s


def test_an_interpolant_of_another_path_is_refused(corner):
    path, grid = corner
    other = path_interpolant(path + 1.0, grid)
    with pytest.raises(ValueError, match="path: an interpolant of another path"):
        retime(path, grid, VEL, ACC, 0.001, path=other)
    with pytest.raises(ValueError, match="path: an interpolant of another path"):
        optimal_duration(path, grid, VEL, ACC, path=path_interpolant(path, grid * 2.0))


@pytest.mark.parametrize("m", [1, 2, 3, 4, 8191, 8192, 8193, 8195, 16387])
def test_program_peaks_are_the_checkers_peaks(m):
    """Blocks of 8192 rows, edges at every offset the 3-row stencil can straddle."""
    rng = np.random.default_rng(m)
    rows = np.cumsum(rng.normal(size=(m, 8)), axis=0)
    for got, want in zip(program_peaks(rows, 0.004), peak_rates(rows, 0.004)):
        assert np.array_equal(got, want)


# --- memory on a long path ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def long_path():
    """100 s at 1 ms: 100 001 raw samples, robot A stopping at 60 % of the way."""
    return synthetic(3, duration=100.0, speed=0.2)


def _peak_bytes(fn):
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        result = fn()
        peak = tracemalloc.get_traced_memory()[1] - before
    finally:
        tracemalloc.stop()
    return result, peak


def test_the_timing_stages_hold_a_few_arrays_per_sample(long_path, monkeypatch):
    """optimal_duration held ~1.6 kB per raw sample (lines of 16 floats, 7 Python lists) and
    retime ~1 kB (the whole coefficient table, every difference array) on this path; now a handful of
    float64 per sample each: the passes' state, the program rows and the interpolant's slopes.
    A path of up to _KEEP_PIECES / _KEEP_SAMPLES keeps its per-piece bounds and lines (a bounded
    few tens of MB, for speed); the long paths this is about do not, as here."""
    monkeypatch.setattr(grid_mod, "_KEEP_PIECES", 1000)
    monkeypatch.setattr(optimal_mod, "_KEEP_SAMPLES", 1000)
    path, grid = long_path
    n = grid.size
    pp = path_interpolant(path, grid)
    optimal, peak_opt = _peak_bytes(lambda: optimal_duration(path, grid, VEL, ACC, path=pp))
    timed, peak_ret = _peak_bytes(lambda: retime(path, grid, VEL, ACC, 0.001, path=pp))
    assert timed.status == "ok" and math.isfinite(optimal)
    assert timed.duration_s >= optimal * (1 - 1e-9)
    assert timed.joints_deg.shape[0] <= 1.01 * n                   # as many program rows as samples
    assert peak_opt / n <= 150, peak_opt / n             # ~12 float64 per sample (107 now)
    assert peak_ret / n <= 200, peak_ret / n             # the rows (72 B) and ~15 float64 (143 now)


# --- the stage LPs: crossings formed only near the caps --------------------------------------------


def test_static_cap_skips_only_where_no_crossing_can_fall_below_the_cap(monkeypatch):
    """_static_cap against min(xs, least crossing) formed for every interval, bit for bit: random
    line tables, with caps put on a crossing of each interval and a few ulps either side of it
    (the cases the skip must not mistake), and caps far below every crossing (skipped)."""
    from coordmotion.planner.repair import topp

    rng = np.random.default_rng(7)
    g, p, q = 400, 12, 13
    cu, mu = rng.uniform(0.5, 2.0, (g, p)), rng.uniform(-1.0, 1.0, (g, p))
    cl, ml = rng.uniform(-2.0, -0.5, (g, q)), rng.uniform(-1.0, 1.0, (g, q))
    cu[:5, -3:], mu[:5, -3:] = np.inf, 0.0                       # absent lines
    cl[5:10, -2:], ml[5:10, -2:] = -np.inf, 0.0
    full = topp._least_crossing(cu, mu, cl, ml)
    ulps = rng.integers(-4, 5, g)
    xs_near = np.where(np.isfinite(full) & (full > 0), full, 1.0) + ulps * np.spacing(np.abs(full) + 1.0)
    xs_near[ulps == 0] = full[ulps == 0]
    xs_far = np.full(g, 1e-3) * np.where(np.isfinite(full) & (full > 0), full, 1.0)
    for xs in (xs_near, xs_far, rng.uniform(0.0, 3.0, g)):
        want = np.minimum(xs, full)
        assert np.array_equal(topp._static_cap(xs, cu, mu, cl, ml), want)
    calls = []
    real = topp._least_crossing
    monkeypatch.setattr(topp, "_least_crossing", lambda *a: calls.append(a[0].shape[0]) or real(*a))
    topp._static_cap(xs_far, cu, mu, cl, ml)
    assert calls and calls[0] < g // 10                            # most intervals skipped
