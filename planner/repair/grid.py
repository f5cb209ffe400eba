"""The timing grid: which raw samples TOPP-RA gets as grid points, and the bounds of P', P''
and P''' over each grid interval.

About ``_TOPP_GRIDPOINTS`` raw samples, spread evenly in the program time each piece is
estimated to take (:func:`path_knots`), so the brisk motion gets the grid and the seconds of
corrector settling that the pace cap crosses in milliseconds get few points; every raw sample
where the local sdot cap changes sharply (a corner) and in the start and stop ramps.

The bounds are computed from the path interpolant block by block (:data:`planner.repair.path.BLOCK`
pieces), never as full-length per-piece arrays: a grid interval's bound is the min/max over its
pieces, the same numbers in any blocking.
"""

from __future__ import annotations

import math

import numpy as np

from coordmotion.limits.tolerances import X_CAP_MAX
from coordmotion.planner.repair.path import BLOCK, blocks, piece_bounds
from coordmotion.planner.repair.reduce import row_min

#: Target grid size, spread in estimated program time: a few ms of program per interval on a
#: brisk cell, so the interval-wide bounds cost little duration near corners.
_TOPP_GRIDPOINTS = 1000
#: Longest grid interval in raw samples, wherever the estimated time puts the knots.
_MAX_STRIDE = 64
#: Refine a grid interval to every raw sample where its sdot cap varies more than this factor.
_REFINE_RATIO = 0.5
#: Grid intervals at either end refined to every raw sample (the start and stop ramps).
_END_INTERVALS = 3
#: Pieces up to which a path keeps its per-piece bounds between the grid placement and the
#: interval bounds (at most 42 MB; the paper cell has 23 280).
_KEEP_PIECES = 131072
#: Which way each bound reduces over the pieces of an interval.
_REDUCE = {"d_lo": np.minimum, "d_hi": np.maximum, "dd_lo": np.minimum, "dd_hi": np.maximum,
           "ddd_abs": np.maximum}


class PieceBounds:
    """The exact bounds of P', P'', |P'''| on every piece of an interpolant pp (a CubicPath or a
    PPoly; N breakpoints, raw s), for any range of pieces (:func:`planner.repair.path.piece_bounds`).

    A path of up to ``_KEEP_PIECES`` pieces keeps them, formed once, for the grid placement
    and the interval bounds; a longer one forms them again per block where asked (they are
    320 bytes per piece).
    """

    def __init__(self, pp):
        self.pp = pp
        self.n = pp.x.shape[0] - 1
        self._all = None
        if self.n <= _KEEP_PIECES:
            self._all = {}
            for lo, hi in blocks(self.n):
                for key, arr in piece_bounds(pp, lo, hi).items():
                    if key not in self._all:
                        self._all[key] = np.empty((self.n, arr.shape[1]))
                    self._all[key][lo:hi] = arr

    def block(self, lo: int, hi: int) -> dict[str, np.ndarray]:
        """Bounds of pieces lo..hi-1, (hi - lo, 8) each."""
        if self._all is None:
            return piece_bounds(self.pp, lo, hi)
        return {key: arr[lo:hi] for key, arr in self._all.items()}

    def blocks(self):
        """(lo, hi) of the blocks that cover the pieces, in order."""
        return blocks(self.n, self.n if self._all is not None else BLOCK)


def piece_xcap(pieces: PieceBounds, pace: np.ndarray, velocity: np.ndarray,
               acceleration: np.ndarray) -> np.ndarray:
    """(N-1,) cap on x = sdot^2 per raw piece from P' alone, P'' alone and the pace cap.

    pace (N-1,) raw s per s; velocity (8,) deg/s, acceleration (8,) deg/s^2. Not a constraint
    (the solver gets the exact rows): a local estimate of how fast the program may cross each
    piece, used to place the grid where the program spends its time.
    """
    cap = np.empty(pieces.n)
    for lo, hi in pieces.blocks():
        seg = pieces.block(lo, hi)
        dd = np.maximum(np.abs(seg["dd_lo"]), np.abs(seg["dd_hi"]))
        d = np.maximum(np.abs(seg["d_lo"]), np.abs(seg["d_hi"]))
        with np.errstate(divide="ignore", over="ignore"):
            cap[lo:hi] = np.minimum(row_min(acceleration / dd), row_min((velocity / d) ** 2))
    return np.minimum(cap, pace ** 2)


def topp_knots(n_samples: int, gridpoints: int | None = None, piece_time=None,
               max_stride: int | None = _MAX_STRIDE) -> np.ndarray:
    """Indices of the raw samples used as grid points, about ``gridpoints`` of them.

    piece_time (N-1,) optional estimate of the program time (s) spent on each raw piece: the knots
    are then spread evenly in that time rather than in s, so that the few seconds of brisk motion
    get the grid, not the raw seconds of corrector settling the program crosses in milliseconds.
    """
    gridpoints = _TOPP_GRIDPOINTS if gridpoints is None else gridpoints
    if piece_time is None:
        stride = max(1, math.ceil((n_samples - 1) / gridpoints))
        idx = np.arange(0, n_samples - 1, stride)
        return np.append(idx, n_samples - 1)
    cum = np.concatenate([[0.0], np.cumsum(piece_time)])
    idx = np.searchsorted(cum, np.linspace(0.0, cum[-1], gridpoints + 1), side="left")
    if max_stride is not None:  # a knot every max_stride raw samples: the bounds stay local
        idx = np.union1d(idx, np.arange(0, n_samples, max_stride))
    return np.union1d(np.clip(idx, 0, n_samples - 1), [0, n_samples - 1])


def refine_knots(cap: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """Add every raw sample of the intervals where the local cap on x, cap (N-1,), changes sharply.

    A corner puts a P'' spike of one or two raw samples inside a grid interval; the
    interval-wide bounds would then hold sdot at the corner's value over the whole interval.
    Where the cap (:func:`piece_xcap`) varies by more than ``_REFINE_RATIO`` across an
    interval, the solver gets every raw sample there instead; likewise in the first and last
    ``_END_INTERVALS`` intervals.
    """
    starts = knots[:-1]
    lo = np.minimum.reduceat(cap, starts)
    hi = np.maximum.reduceat(cap, starts)
    n_int = knots.size - 1
    sharp = np.flatnonzero(lo < _REFINE_RATIO * hi)
    # the ramps from and to rest are often shorter than one interval: refine the ends too
    ends = np.r_[0:min(_END_INTERVALS, n_int), max(n_int - _END_INTERVALS, 0):n_int]
    extra = [np.arange(knots[i], knots[i + 1]) for i in np.union1d(sharp, ends)]
    return np.union1d(knots, np.concatenate(extra))


def path_knots(pieces: PieceBounds, pace: np.ndarray, grid: np.ndarray, velocity: np.ndarray,
               acceleration: np.ndarray) -> np.ndarray:
    """The timing grid of a path on grid (N,) raw s: knot indices, spread in estimated program
    time, refined at sharp changes. The estimate of each piece is its raw time over its local
    sdot cap (which the pace cap, at most PACE_MAX, keeps finite)."""
    cap = piece_xcap(pieces, pace, velocity, acceleration)
    knots = topp_knots(grid.shape[0], piece_time=np.diff(grid) / np.sqrt(cap))
    return refine_knots(np.minimum(cap, X_CAP_MAX), knots)


def interval_bounds(pieces: PieceBounds, pace: np.ndarray, knots: np.ndarray) -> dict[str, np.ndarray]:
    """Bounds of P', P'', |P'''| (d_lo, d_hi, dd_lo, dd_hi, ddd_abs) and the pace cap over each
    grid interval [knots[i], knots[i+1]]: (G, 8) each, pace (G,)."""
    starts = knots[:-1]
    n_int, n_pieces = starts.shape[0], pieces.n
    parts: dict[str, list[np.ndarray]] = {key: [] for key in _REDUCE}
    i = 0
    while i < n_int:  # blocks of whole intervals, about BLOCK pieces each
        j = max(i + 1, int(np.searchsorted(starts, starts[i] + BLOCK, side="left")))
        lo, hi = int(starts[i]), (int(starts[j]) if j < n_int else n_pieces)
        for key, arr in pieces.block(lo, hi).items():
            parts[key].append(_REDUCE[key].reduceat(arr, starts[i:j] - lo, axis=0))
        i = j
    out = {key: np.concatenate(arrs) for key, arrs in parts.items()}
    out["pace"] = np.minimum.reduceat(pace, starts)
    return out
