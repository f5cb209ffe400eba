"""Coordinated time-optimal re-timing of a raw joint path (TOPP-RA).

The raw generator gives ``path_deg`` (N, 8) at raw times ``grid_s`` (N,). We keep the geometry and
re-time it with ONE path parameter ``s`` (raw seconds) for all eight joints, so the pair keeps
its relative pose, under joint velocity and acceleration limits and the pace cap
``ds/dt <= pace`` per raw piece (contract v1.1; built by :mod:`planner.repair.pace`: no TCP faster
than the larger of its programmed and its raw speed; 1 is the raw generator's pace).

The steps, each in its module:

* Path interpolant: a local C1 cubic Hermite through every raw sample (:mod:`planner.repair.path`).
* Grid: about a thousand raw samples, spread in estimated program time and refined at corners
  and at the ends, with the exact bounds of P' and P'' over each interval (:mod:`planner.repair.grid`).
* Solver: TOPP-RA's backward and forward passes with each stage's LP solved exactly
  (:mod:`planner.repair.topp`; toppra's seidel solver returns NaN on the pace cap's range of x).
* Parametrization: constant sddot per interval (toppra's ``ParametrizeConstAccel`` semantics;
  a spline through the grid overshoots the acceleration limit), evaluated vectorised.
* Output: the duration is rounded up to a whole number of periods by a uniform time stretch
  (factor >= 1 lowers velocity and acceleration), rows are P(s(k dt)), the first row is the
  first raw sample and the last row exactly the last one, at rest.
* Margin: limits are multiplied by ``_LIMIT_MARGIN`` before the solver sees them (round-off
  and the sampling between grid points); the sampled program is then re-checked by finite
  differences and, if it still fails, re-timed with a margin ``_RETRY_FACTOR`` tighter, at most
  ``_RETRIES`` times.

:func:`optimal_duration` (:mod:`planner.repair.optimal`) is a second route to the same optimum
(the report quotes the ratio): the classical phase-plane integration on every raw sample of the
same interpolant, which a caller builds once and gives to both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coordmotion.limits.checks import exceeds, finite_differences
from coordmotion.limits.tolerances import STEP_COUNT_SLACK
from coordmotion.planner.cell import MAX_SAMPLES
from coordmotion.planner.repair.arguments import (N_JOINTS, check_interpolant, check_limit, check_pace,
                                      check_path, check_positive)
from coordmotion.planner.repair.grid import PieceBounds, interval_bounds, path_knots
from coordmotion.planner.repair.optimal import optimal_duration  # noqa: F401  (the reference route, re-exported)
from coordmotion.planner.repair.path import CubicPath, blocks, pchip_path
from coordmotion.planner.repair.topp import topp, velocity_xcap
from coordmotion.planner.types import Status

#: Limits given to the solver, as a fraction of the caller's: covers round-off and the sampling
#: of the constant-acceleration profile between grid points, far below any real overshoot.
_LIMIT_MARGIN = 0.995
#: Tightening factor and count when the finite-difference re-check of the program still fails.
_RETRY_FACTOR = 0.98
_RETRIES = 3
#: Program rows per block of the finite-difference re-check.
_PEAK_BLOCK = 8192


@dataclass(frozen=True)
class Retimed:
    """A re-timed program.

    status: ok, infeasible (no timing of this path exists) or failed.
    joints_deg: (M, 8) program rows (deg) at t = k * sample_time, k = 0..M-1; (0, 8) unless ok.
    path_s: (M,) path parameter (raw seconds) of each row; (0,) unless ok.
    duration_s: (M - 1) * sample_time (s); nan unless ok.
    message: what happened, in words.
    """

    status: Status
    joints_deg: np.ndarray
    path_s: np.ndarray
    duration_s: float
    message: str


def failed(status: Status, message: str) -> Retimed:
    return Retimed(status, np.zeros((0, N_JOINTS)), np.zeros(0), math.nan, message)


# ---------------------------------------------------------------------------------------------
# constant-acceleration parametrization, sampled


def const_accel_times(ss: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Times (G+1,) at the grid points under constant sddot per interval (ParametrizeConstAccel)."""
    sd = np.sqrt(np.maximum(x, 0.0))
    with np.errstate(divide="ignore", over="ignore"):
        dt = 2 * np.diff(ss) / (sd[:-1] + sd[1:])
    return np.concatenate([[0.0], np.cumsum(dt)])


def const_accel_eval(ss: np.ndarray, x: np.ndarray, ts: np.ndarray, t: np.ndarray):
    """s, sdot, sddot at times t (any shape) for grid ss, x = sdot^2 and grid times ts."""
    sd = np.sqrt(np.maximum(x, 0.0))
    u = 0.5 * np.diff(x) / np.diff(ss)
    idx = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, ss.shape[0] - 2)
    tau = np.clip(t - ts[idx], 0.0, None)
    s = ss[idx] + sd[idx] * tau + 0.5 * u[idx] * tau * tau
    return s, sd[idx] + u[idx] * tau, u[idx]


def sample_rows(pp, s: np.ndarray, path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows P(s) with s clipped to the path and made monotone; first/last rows exact samples."""
    s_end = pp.x[-1]
    s = np.maximum.accumulate(np.clip(s, pp.x[0], s_end))
    s[-1] = s_end
    rows = pp(s)
    rows[s <= pp.x[0]] = path[0]
    rows[s >= s_end] = path[-1]
    return rows, s


def first_violation(rows, dt, velocity, acceleration, jerk=None) -> str:
    """'' if the program meets the limits by finite differences, else a description."""
    pv, pa, pj = program_peaks(rows, dt)
    tests = [("velocity", pv, velocity), ("acceleration", pa, acceleration)]
    if jerk is not None:
        tests.append(("jerk", pj, jerk))
    for kind, peak, limit in tests:
        if np.any(exceeds(peak, limit)):
            j = int(np.argmax(peak / limit))
            return f"{kind} of {'AB'[j // 4]}.jt{j % 4 + 1}: {peak[j]:.6g} > {limit[j]:.6g}"
    return ""


def program_peaks(rows: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Peak |velocity|, |acceleration|, |jerk| per joint (8,) of program rows (M, 8) deg at period
    dt s, rest before and after: the checker's own differences (limits.checks.finite_differences),
    taken on blocks of rows so that no full-length difference array is held.

    The difference at time t uses rows t-3..t; a block of times [lo, hi) is differenced on rows
    lo-3..hi-1 (the checker's padding then is the real rest only at the program's two ends,
    which is why only the times whose rows lie inside the block are kept).
    """
    m = rows.shape[0]
    peaks = [np.zeros(rows.shape[1]) for _ in range(3)]
    for lo, hi in blocks(m, _PEAK_BLOCK):
        first = max(lo - 3, 0)
        end = hi + 3 if hi == m else hi                    # the rest after the last row
        for peak, diff in zip(peaks, finite_differences(rows[first:hi], dt)):
            np.maximum(peak, np.abs(diff[lo - first:end - first]).max(axis=0), out=peak)
    return peaks[0], peaks[1], peaks[2]


def single_row(path: np.ndarray, grid: np.ndarray) -> Retimed:
    return Retimed(Status.OK, path[:1].copy(), grid[:1].copy(), 0.0,
                   "zero-length path: a single row")


class _TooLong(ValueError):
    """A profile whose duration cannot be sampled (infinite, or past MAX_SAMPLES rows)."""


def program_from_profile(pp, path, ss, x, dt) -> tuple[np.ndarray, np.ndarray, float]:
    """Sample a constant-acceleration profile at period dt, stretched to a whole period count."""
    ts = const_accel_times(ss, x)
    total = ts[-1]
    if not total / dt <= MAX_SAMPLES:  # an infinite or absurd duration: the solver said ok, we don't
        raise _TooLong(f"the re-timed program would take {total:.4g} s, more than {MAX_SAMPLES:.0e} "
                       f"samples at {dt:g} s")
    m = max(1, math.ceil(total / dt - STEP_COUNT_SLACK)) + 1
    stretch = (m - 1) * dt / total
    s, _, _ = const_accel_eval(ss, x, ts, np.arange(m) * dt / stretch)
    rows, s = sample_rows(pp, s, path)
    return rows, s, (m - 1) * dt


def path_interpolant(path_deg, grid_s) -> CubicPath:
    """The interpolant of a raw path (N, 8) deg on grid_s (N,) s that :func:`retime` and
    :func:`optimal_duration` both use: a caller timing a path more than once builds it once."""
    return pchip_path(*check_path(path_deg, grid_s))


def retime(path_deg, grid_s, velocity_deg_s, acceleration_deg_s2, sample_time_s, *,
           limit_scale=1.0, pace=1.0, path: CubicPath | None = None) -> Retimed:
    """Time-optimal re-timing of the raw path under joint velocity/acceleration and pace caps.

    path_deg: (N, 8) deg at raw times grid_s: (N,) s. velocity_deg_s (8,) deg/s,
    acceleration_deg_s2 (8,) deg/s^2, both multiplied by limit_scale (> 0). sample_time_s: output
    period (s). pace: cap on ds/dt (raw seconds per second), a number or one per raw piece
    (N-1,), see planner.repair.pace. path: the interpolant of this path
    (:func:`planner.repair.path.pchip_path`) if the caller has it already. Returns Retimed.
    """
    path_arr, grid = check_path(path_deg, grid_s)
    scale = check_positive("limit_scale", limit_scale)
    vel = check_limit("velocity_deg_s", velocity_deg_s) * scale
    acc = check_limit("acceleration_deg_s2", acceleration_deg_s2) * scale
    dt = check_positive("sample_time_s", sample_time_s)
    pace = check_pace(pace, grid.shape[0] - 1)
    if np.all(path_arr == path_arr[0]):
        return single_row(path_arr, grid)
    pp = pchip_path(path_arr, grid) if path is None else check_interpolant(path, path_arr, grid)
    pieces = PieceBounds(pp)
    knots = path_knots(pieces, pace, grid, vel, acc)
    return _timed_on_grid(pp, path_arr, grid[knots], interval_bounds(pieces, pace, knots), vel, acc, dt)


def _timed_on_grid(pp, path, ss, bounds, vel, acc, dt) -> Retimed:
    """TOPP-RA on grid ss (G+1,) raw s with interval bounds, sampled at dt and re-checked;
    re-timed with a tighter margin while the sampled program breaks a limit."""
    margin = _LIMIT_MARGIN
    problem = ""
    for attempt in range(_RETRIES + 1):
        status, x, msg = topp(ss, bounds, acc * margin, velocity_xcap(bounds, vel * margin))
        if status != "ok":
            return failed(status, msg)
        try:
            rows, s, duration = program_from_profile(pp, path, ss, x, dt)
        except _TooLong as exc:
            return failed(Status.FAILED, str(exc))
        problem = first_violation(rows, dt, vel, acc)
        if not problem:
            note = "" if attempt == 0 else f" after {attempt} tightening(s) to {margin:.4f}"
            return Retimed(Status.OK, rows, s, duration, f"{msg}; {len(ss)} grid points{note}")
        margin *= _RETRY_FACTOR
    return failed(Status.FAILED, f"sampled program still breaks a limit: {problem}")
