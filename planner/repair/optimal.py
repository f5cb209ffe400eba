"""The reference time-optimal duration of a path: a second route to the optimum the re-timing
aims at, which the report quotes as the program's ratio to it.

Independent of the TOPP-RA solver (it shares only the path interpolant): the classical
phase-plane method on every raw sample. At each sample the joint acceleration limits bound
sddot by lines in x = sdot^2 (q'' = P' sddot + P'' x, both one-sided P'' used at a sample).
The maximum velocity curve (MVC) is the least of the pace cap, the joint velocity caps and the
acceleration cap (the largest x where some sddot still fits, found by bisection); then a backward
pass at maximum deceleration from rest at the end, a forward pass at maximum acceleration from
rest at the start clipped by it, and the duration is the sum of 2 ds / (sdot_k + sdot_k+1).

Cost: the lines of every sample are formed per block of samples, in a (16, samples) layout;
a path of up to ``_KEEP_SAMPLES`` samples keeps them for both passes, a longer one forms them
again for the forward pass instead of holding them whole. The passes step one by one only off
their caps (:func:`planner.repair.recursion.anchored_recursion`): 15 steps on the paper cell.
"""

from __future__ import annotations

import math

import numpy as np

from coordmotion.planner.repair.arguments import check_interpolant, check_limit, check_pace, check_path
from coordmotion.planner.repair.path import CubicPath, blocks, pchip_path
from coordmotion.planner.repair.recursion import anchored_recursion

#: |P'| (deg per raw s) below which a joint counts as not moving at a sample: its acceleration
#: limit then bounds x directly (|P'' x| <= a) instead of a line in sddot.
_STILL_SLOPE = 1e-12
#: Bisection steps of the acceleration cap on x: 2^-60 of the velocity cap, below round-off.
_BISECTIONS = 60
#: Samples per block of lines: a block's few (16, block) float64 temporaries stay in the cache.
_LINE_BLOCK = 4096
#: Samples up to which a path keeps every block of lines for both passes (at most ~26 MB; the
#: paper cell has 23 281).
_KEEP_SAMPLES = 65536
#: Samples per block of lines formed for the steps off the caps.
_STEP_BLOCK = 2048


def optimal_duration(path_deg, grid_s, velocity_deg_s, acceleration_deg_s2, *, pace=1.0,
                     path: CubicPath | None = None) -> float:
    """Reference time-optimal duration (s) of the raw path under joint velocity, acceleration and
    pace caps (see the module doc).

    path_deg: (N, 8) deg at raw times grid_s: (N,) s; velocity_deg_s (8,) deg/s;
    acceleration_deg_s2 (8,) deg/s^2; pace: cap on ds/dt, a number or one per raw piece (N-1,).
    path: the interpolant of this path if the caller has it already (the re-timing builds the
    same one), else it is built here.
    """
    path_arr, grid = check_path(path_deg, grid_s)
    vel = check_limit("velocity_deg_s", velocity_deg_s)
    acc = check_limit("acceleration_deg_s2", acceleration_deg_s2)
    pace = check_pace(pace, grid.shape[0] - 1)
    if np.all(path_arr == path_arr[0]):
        return 0.0
    pp = pchip_path(path_arr, grid) if path is None else check_interpolant(path, path_arr, grid)
    return reference_duration(pp, acc, vel, pace)


def reference_duration(pp: CubicPath, acceleration: np.ndarray, velocity: np.ndarray,
                       pace: np.ndarray) -> float:
    """Time-optimal duration (s) of the interpolant pp (N breakpoints, raw s) under joint
    acceleration (8,) deg/s^2, velocity (8,) deg/s and the pace cap (N-1,) raw s per s; inf if
    the path cannot be crossed (a zero speed inside)."""
    grid = pp.x
    lines = _SampleLines(pp, acceleration)
    mvc, lo_at_mvc = _max_velocity_curve(lines, velocity, _pace_at_samples(pace))
    two_ds = 2 * np.diff(grid)
    back = _backward(mvc, lo_at_mvc, two_ds, lines)
    fwd = _forward(back, two_ds, lines)
    sd = np.sqrt(fwd)
    pair = sd[:-1] + sd[1:]
    if np.any(pair <= 0):
        return math.inf
    return float(np.sum(2 * np.diff(grid) / pair))


def _pace_at_samples(pace: np.ndarray) -> np.ndarray:
    """(N,) cap on x at each sample: the pace caps of both pieces that meet there, squared."""
    return np.minimum(np.r_[pace[:1], pace], np.r_[pace, pace[-1:]]) ** 2


class _SampleLines:
    """The sddot bounds of each sample as lines in x, formed for a block of samples on demand:
    lo = max_j(lo_a + slope x), hi = min_j(up_a + slope x) over the 16 (joint, side of P'') pairs,
    and still_cap, the cap on x of the joints that do not move there. Arrays are (16, samples),
    so the reductions over the pairs run along the long axis (a tenth of the cost of (samples, 16)).

    A path of up to ``_KEEP_SAMPLES`` samples keeps its blocks, formed once for both passes; a
    longer one keeps only the last and forms the others again for the forward pass, rather than
    holding about 400 bytes per sample.
    """

    def __init__(self, pp: CubicPath, acceleration: np.ndarray):
        self.pp = pp
        self.n = pp.x.shape[0]
        self.lim = acceleration[:, None]
        self._kept: dict[tuple[int, int], tuple] = {}
        self._keep_all = self.n <= _KEEP_SAMPLES
        self._step = (0, 0, None)

    def blocks(self):
        """(lo, hi) of the blocks that cover the samples, in order."""
        return blocks(self.n, _LINE_BLOCK)

    def block(self, lo: int, hi: int):
        """(up_a, lo_a, slope) (16, hi - lo) each, still_cap (hi - lo,) and P' (8, hi - lo) of
        samples lo..hi-1."""
        if (lo, hi) not in self._kept:
            if not self._keep_all:
                self._kept.clear()
            self._kept[lo, hi] = self._lines(lo, hi)
        return self._kept[lo, hi]

    def row(self, k: int):
        """(up_a, lo_a, slope) (16,) each of sample k (the steps off the caps), from a kept block."""
        for (lo, hi), lines in [*self._kept.items(), (self._step[:2], self._step[2])]:
            if lo <= k < hi:
                return lines[0][:, k - lo], lines[1][:, k - lo], lines[2][:, k - lo]
        lo = k - k % _STEP_BLOCK
        hi = min(lo + _STEP_BLOCK, self.n)
        self._step = (lo, hi, self._lines(lo, hi))
        return self.row(k)

    def _lines(self, lo: int, hi: int):
        d1, q2 = self._derivatives(lo, hi)
        lim = self.lim
        moving = np.abs(d1) > _STILL_SLOPE                  # (8, R), the same for both sides
        safe = np.where(moving, d1, 1.0)
        ratio = lim / safe
        up_8 = np.where(moving, np.where(d1 > 0, ratio, -ratio), np.inf)   # intercept, upper bound
        lo_8 = np.where(moving, np.where(d1 > 0, -ratio, ratio), -np.inf)
        moving16 = np.concatenate([moving, moving])
        slope = np.where(moving16, -q2 / np.concatenate([safe, safe]), 0.0)
        with np.errstate(divide="ignore", over="ignore"):
            still_cap = np.where(moving16, np.inf, np.concatenate([lim, lim]) / np.abs(q2)).min(axis=0)
        return np.concatenate([up_8, up_8]), np.concatenate([lo_8, lo_8]), slope, still_cap, d1

    def _derivatives(self, lo: int, hi: int):
        """P' (8, hi - lo) and P'' from the piece on the right, then on the left (16, hi - lo),
        of samples lo..hi-1 (the last sample's right side is its left one, the first sample's
        left side its right one)."""
        pp, last = self.pp, self.n - 2                      # last piece
        # P' at a breakpoint is the slope there (the cubic's value at tau = 0 differs at most in
        # the sign of a zero, which nothing here reads); at the last one, the last piece's end
        d1 = pp.d[lo:hi].T.copy()
        if hi == self.n:
            d1[:, -1] = pp(pp.x[-1:], 1)[0]
        p_lo, p_hi = max(lo - 1, 0), min(hi, last + 1)      # pieces lo-1 .. hi-1 that exist
        c3, c2, _, _ = pp.coefficients(p_lo, p_hi)
        h = (pp.x[p_lo + 1:p_hi + 1] - pp.x[p_lo:p_hi])[:, None]
        right, left = (2 * c2).T, (6 * c3 * h + 2 * c2).T  # P'' at the start, end of a piece
        q2 = np.empty((2 * d1.shape[0], hi - lo))
        a, b = q2[:d1.shape[0]], q2[d1.shape[0]:]
        n_right = min(hi, last + 1) - lo                     # samples that start a piece
        a[:, :n_right] = right[:, lo - p_lo:lo - p_lo + n_right]
        if hi == self.n:
            a[:, -1] = left[:, -1]
        first = 1 if lo == 0 else 0                          # samples that end a piece
        b[:, first:] = left[:, lo + first - 1 - p_lo:hi - 1 - p_lo]
        if lo == 0:
            b[:, 0] = right[:, 0]
        return d1, q2


def _max_velocity_curve(lines: _SampleLines, velocity: np.ndarray, pace_x: np.ndarray):
    """The MVC (N,) on x and the least sddot there, lo (N,), block by block."""
    mvc, lo_at_mvc = np.empty(lines.n), np.empty(lines.n)
    vel = velocity[:, None]
    for lo, hi in lines.blocks():
        up_a, lo_a, slope, still_cap, d1 = lines.block(lo, hi)
        with np.errstate(divide="ignore", over="ignore"):
            vcap = np.min(np.where(np.abs(d1) > 0, (vel / np.abs(d1)) ** 2, np.inf), axis=0)
        cap = np.minimum(np.minimum(vcap, still_cap), pace_x[lo:hi])
        _acceleration_cap(cap, up_a, lo_a, slope)
        mvc[lo:hi] = cap
        lo_at_mvc[lo:hi] = np.max(lo_a + slope * cap, axis=0)
    return mvc, lo_at_mvc


def _width(up_a, lo_a, slope, x):
    """Width hi - lo of the sddot interval at x (samples)."""
    return np.min(up_a + slope * x, axis=0) - np.max(lo_a + slope * x, axis=0)


def _acceleration_cap(cap, up_a, lo_a, slope) -> None:
    """Lower cap (in place) to the largest x where some sddot still fits, where the
    acceleration bound cuts below it (a few samples near corners): bisection, the width of the
    sddot interval being concave in x."""
    short = np.flatnonzero(_width(up_a, lo_a, slope, cap) < 0)
    if not short.size:
        return
    up_a, lo_a, slope = up_a[:, short], lo_a[:, short], slope[:, short]
    lo_x, hi_x = np.zeros(short.size), cap[short].copy()
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo_x + hi_x)
        good = _width(up_a, lo_a, slope, mid) >= 0
        lo_x = np.where(good, mid, lo_x)
        hi_x = np.where(good, hi_x, mid)
    cap[short] = lo_x


def _backward(mvc, lo_at_mvc, two_ds, lines: _SampleLines) -> np.ndarray:
    """x (N,) at maximum deceleration from rest at the end, under the MVC: x_k = min(mvc_k,
    max(0, x_k+1 - 2 ds_k lo_k+1(x_k+1))), stepped from the end (reversed index j = N-1-k)."""
    n = mvc.shape[0]

    def step(j, xn):  # x_k+1 = xn off the MVC; the builtins' max(0, v) and min(v, m)
        k = n - 2 - j
        _, lo_a, slope = lines.row(k + 1)
        v = xn - two_ds[k] * max(lo_a + slope * xn)
        v = v if v > 0.0 else 0.0
        return v if v < mvc[k] else float(mvc[k])

    v = mvc[1:] - two_ds * lo_at_mvc[1:]
    v = np.where(v > 0.0, v, 0.0)
    on_mvc = np.where(v < mvc[:-1], v, mvc[:-1])            # x_k where x_k+1 is on the MVC
    return anchored_recursion(0.0, mvc[::-1], on_mvc[::-1], step)[::-1].copy()


def _forward(back, two_ds, lines: _SampleLines) -> np.ndarray:
    """x (N,) at maximum acceleration from rest at the start, under the backward curve:
    x_k+1 = min(back_k+1, max(0, x_k + 2 ds_k hi_k(x_k)))."""
    def step(k, xk):  # x_k off the backward curve, hence below the MVC too
        up_a, _, slope = lines.row(k)
        v = xk + two_ds[k] * min(up_a + slope * xk)
        v = v if v > 0.0 else 0.0
        return v if v < back[k + 1] else float(back[k + 1])

    hi_at_back = np.empty(lines.n)                         # sddot's cap on the backward curve
    for lo, hi in lines.blocks():
        up_a, _, slope, _, _ = lines.block(lo, hi)
        hi_at_back[lo:hi] = np.min(up_a + slope * back[lo:hi], axis=0)
    v = back[:-1] + two_ds * hi_at_back[:-1]
    v = np.where(v > 0.0, v, 0.0)
    return anchored_recursion(0.0, back, np.where(v < back[1:], v, back[1:]), step)
