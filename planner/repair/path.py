"""The path interpolant of the timing, P(s): joints (deg) against the path parameter s (raw s).

A local C1 cubic Hermite through every raw sample (:func:`pchip_path`). The raw path has corners
(one robot stops on its goal, corrector transients); a C2 cubic spline rings there, a polyline
has an infinite second derivative at every sample. The Hermite cubic passes through the samples,
bends only the piece at a corner, and its second derivative is bounded (piecewise linear), which
is all the acceleration check needs: with q(t) = P(s(t)) C1 in t, the second finite difference
at any period is a weighted mean of the continuous acceleration, so continuous limits carry over
to the sampled program.

Also here: the finite-difference derivatives of the samples themselves (:func:`sample_derivatives`),
the textbook's and the evaluation's model of a path, which the reference optimum uses and the
re-timing tries first; and the exact min/max of P', P'' and |P'''| on each polynomial piece (:func:`piece_bounds`),
closed form since the pieces are cubics, for this interpolant and for any piecewise cubic in
scipy's PPoly layout (the jerk timing's C2 spline).

Memory: a path of N samples keeps its samples and slopes, (N, 8) each; the polynomial
coefficients are formed per block of ``BLOCK`` pieces where they are needed, never for the whole
path at once (they were 256 bytes per raw sample, the largest array of a long cell's timing).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Pieces (or samples) per block of the vectorised passes over a path: a block's temporaries, a
#: few (BLOCK, 8) float64, stay in the cache (twice as fast as 16 k on the paper cell's 23 k
#: pieces) and no full-length temporary is built.
BLOCK = 2048


def blocks(n: int, size: int = BLOCK):
    """(lo, hi) bounds covering range(n) in steps of ``size``."""
    return ((lo, min(lo + size, n)) for lo in range(0, n, size))


@dataclass(frozen=True)
class CubicPath:
    """A C1 piecewise cubic in Hermite form, numpy only (importing scipy.interpolate costs a cold
    ``check`` about half a second).

    x: (N,) breakpoints s (raw seconds); y: (N, 8) values (deg); d: (N, 8) slopes dP/ds (deg per
    raw second). Piece k is the cubic on [x[k], x[k+1]] with these end values and slopes.
    """

    x: np.ndarray
    y: np.ndarray
    d: np.ndarray

    @property
    def n_pieces(self) -> int:
        return self.x.shape[0] - 1

    def coefficients(self, lo: int = 0, hi: int | None = None):
        """(c3, c2, c1, c0) of pieces lo..hi-1, each (hi - lo, 8), highest power first, in the local
        coordinate tau = s - x[k] in [0, h_k] (scipy's PPoly layout, one array per power)."""
        hi = self.n_pieces if hi is None else hi
        return self._coefficients(slice(lo, hi), slice(lo + 1, hi + 1))

    def _coefficients(self, k, k1):
        """Coefficients of the pieces k (an index array or a slice), k1 the pieces' ends."""
        h = (self.x[k1] - self.x[k])[:, None]
        m = (self.y[k1] - self.y[k]) / h
        d0, d1 = self.d[k], self.d[k1]
        return (d0 + d1 - 2.0 * m) / (h * h), (3.0 * m - 2.0 * d0 - d1) / h, d0, self.y[k]

    @property
    def c(self) -> np.ndarray:
        """All coefficients, (4, N-1, 8) (a full-length array: for small paths and tests)."""
        return np.stack(self.coefficients())

    def __call__(self, s, nu: int = 0) -> np.ndarray:
        """Value (nu = 0, deg) or first derivative (nu = 1, deg per raw s) at s: (M,) -> (M, 8);
        a point on a breakpoint takes the piece that starts there, the last one the last piece."""
        if nu not in (0, 1):
            raise ValueError(f"nu: expected 0 or 1, got {nu!r}")
        s = np.asarray(s, dtype=np.float64)
        out = np.empty((s.shape[0], self.y.shape[1]))
        for lo, hi in blocks(s.shape[0]):
            sb = s[lo:hi]
            k = np.clip(np.searchsorted(self.x, sb, side="right") - 1, 0, self.n_pieces - 1)
            tau = (sb - self.x[k])[:, None]
            c3, c2, c1, c0 = self._coefficients(k, k + 1)
            if nu == 0:
                out[lo:hi] = ((c3 * tau + c2) * tau + c1) * tau + c0
            else:
                out[lo:hi] = (3.0 * c3 * tau + 2.0 * c2) * tau + c1
        return out


def _end_slope(h0, h1, m0, m1):
    """PCHIP's end slope (Fritsch-Carlson's three-point formula, kept inside the end secant's
    sign and 3x its size), as scipy's PchipInterpolator takes it."""
    d = ((2.0 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    d = np.where(np.sign(d) != np.sign(m0), 0.0, d)
    return np.where((np.sign(m0) != np.sign(m1)) & (np.abs(d) > np.abs(3.0 * m0)), 3.0 * m0, d)


def pchip_path(path: np.ndarray, grid: np.ndarray) -> CubicPath:
    """C1 cubic Hermite through every raw sample: path (N, 8) deg at grid (N,) raw s.

    Slopes at the samples: the three-point (parabola) slope, second-order accurate, so P'' is
    the path's own curvature where the path is smooth; 0 next to a piece where a joint does not
    move at all (a robot at rest: the cubic stays on the stop). The end slopes are PCHIP's.
    Local: a corner (a robot stopping on its goal) bends one piece, with no ringing beyond it
    (a C2 spline rings there), and a slope of half the approach speed overshoots the stop by
    under 0.08 * h * |q'| (h the raw period), a thousandth of a degree at 1 ms.
    Fritsch-Carlson (scipy's PCHIP, used until 2026-12) zeroes the slope at every sample next to
    a turning point of a joint: that tripled P'' there and made programs up to 12 % slower than
    the limits allow on a smooth path whose acceleration limits bind.
    The path array is kept, not copied: the caller does not change it afterwards.
    """
    grid = np.asarray(grid, dtype=np.float64)
    n = path.shape[0]
    d = np.empty_like(path)
    if n == 2:
        d[:] = (path[1] - path[0]) / (grid[1] - grid[0])
        return CubicPath(grid, path, d)
    for lo, hi in blocks(n - 2):  # interior samples lo+1 .. hi, from pieces lo .. hi
        h = (grid[lo + 1:hi + 2] - grid[lo:hi + 1])[:, None]
        m = (path[lo + 1:hi + 2] - path[lo:hi + 1]) / h
        ml, mr, hl, hr = m[:-1], m[1:], h[:-1], h[1:]
        parabola = (hr * ml + hl * mr) / (hl + hr)
        d[lo + 1:hi + 1] = np.where((ml == 0) | (mr == 0), 0.0, parabola)
    for end, piece, inner in ((0, 0, 1), (-1, -1, -2)):  # the two pieces at each end
        h = np.diff(grid[:3] if end == 0 else grid[-3:])[:, None]
        m = np.diff(path[:3] if end == 0 else path[-3:], axis=0) / h
        d[end] = _end_slope(h[piece], h[inner], m[piece], m[inner])
    return CubicPath(grid, path, d)


def _piece_coefficients(pp, lo: int, hi: int):
    """(c3, c2, c1, h) of pieces lo..hi-1 of a CubicPath or a scipy PPoly, h (hi - lo, 1)."""
    if isinstance(pp, CubicPath):
        c3, c2, c1, _ = pp.coefficients(lo, hi)
    else:
        c3, c2, c1 = pp.c[0, lo:hi], pp.c[1, lo:hi], pp.c[2, lo:hi]
    return c3, c2, c1, (pp.x[lo + 1:hi + 1] - pp.x[lo:hi])[:, None]


def piece_bounds(pp, lo: int, hi: int) -> dict[str, np.ndarray]:
    """Exact min/max of P' (deg per raw s), P'' and |P'''| on pieces lo..hi-1; each (hi - lo, 8):
    d_lo, d_hi, dd_lo, dd_hi, ddd_abs. pp: a CubicPath or a piecewise cubic in PPoly layout."""
    c3, c2, c1, h = _piece_coefficients(pp, lo, hi)
    c3x3, c2x2, c3x6 = 3 * c3, 2 * c2, 6 * c3          # each formed once, the same floats
    d0 = c1
    d1 = c3x3 * h * h + c2x2 * h + c1
    with np.errstate(divide="ignore", invalid="ignore"):  # a straight piece: c3 = 0, no vertex
        tau = -c2 / c3x3
        inside = (tau > 0) & (tau < h)                  # false for inf and NaN too
        vertex = np.where(inside, c1 - c2 * c2 / c3x3, d0)
    dd1 = c3x6 * h + c2x2
    return {
        "d_lo": np.minimum(np.minimum(d0, d1), vertex), "d_hi": np.maximum(np.maximum(d0, d1), vertex),
        "dd_lo": np.minimum(c2x2, dd1), "dd_hi": np.maximum(c2x2, dd1),
        "ddd_abs": np.abs(c3x6),
    }


def sample_derivatives(samples: np.ndarray, grid: np.ndarray, lo: int, hi: int):
    """P' and P'' (hi - lo, 8) each of samples lo..hi-1 of a path (N, 8) deg at grid (N,) raw s,
    by finite differences on the samples, no interpolant: P' the second-order central difference
    (numpy.gradient's on an uneven grid, one-sided at the two ends), P'' the second difference
    2 (m_right - m_left) / (h_left + h_right) of the chords' slopes m, the first and last sample
    taking their neighbour's (tests/first_principles.py writes the same from the textbook)."""
    n = grid.shape[0]
    first, end = max(lo - 1, 0), min(hi + 1, n)          # samples lo-1 .. hi that exist
    h = np.diff(grid[first:end])[:, None]
    m = np.diff(samples[first:end], axis=0) / h          # chords first .. end-2
    d1 = np.empty((hi - lo, samples.shape[1]))
    d2 = np.empty_like(d1)
    inner_lo, inner_hi = max(lo, 1), min(hi, n - 1)      # samples with both neighbours
    if inner_hi > inner_lo:
        left = slice(inner_lo - first - 1, inner_hi - first - 1)   # the chord left of each
        right = slice(inner_lo - first, inner_hi - first)          # and right of each
        hl, hr, ml, mr = h[left], h[right], m[left], m[right]
        d1[inner_lo - lo:inner_hi - lo] = (hr * ml + hl * mr) / (hl + hr)
        d2[inner_lo - lo:inner_hi - lo] = 2.0 * (mr - ml) / (hl + hr)
    if lo == 0:
        d1[0] = m[0]
        d2[0] = _second_difference(samples, grid, 1) if n > 2 else 0.0
    if hi == n:
        d1[-1] = m[-1]
        d2[-1] = _second_difference(samples, grid, n - 2) if n > 2 else 0.0
    return d1, d2


def _second_difference(samples: np.ndarray, grid: np.ndarray, k: int) -> np.ndarray:
    """The second difference (8,) at inner sample k."""
    hl, hr = grid[k] - grid[k - 1], grid[k + 1] - grid[k]
    return 2.0 * ((samples[k + 1] - samples[k]) / hr - (samples[k] - samples[k - 1]) / hl) / (hl + hr)
