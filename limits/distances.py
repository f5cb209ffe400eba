"""Closed-form distances between segments, capsules and boxes, vectorised in numpy.

Every function broadcasts over leading axes: points are (..., 3) in mm, results (...) in mm.
A capsule is a segment with a radius, so capsule-capsule is segment-segment minus both radii
and capsule-box is segment-box minus the radius; a result at or under zero means the bodies
touch or overlap (then it is not a penetration depth).

- :func:`segment_segment` follows Ericson, *Real-Time Collision Detection* (2005), 5.1.9: the
  closest parameters of the two infinite lines, clamped to the segments in the order that keeps
  them closest, with the parallel case taken at s = 0; and the least of that and the four
  endpoint-to-segment distances, which keeps nearly parallel segments exact to round-off.
- :func:`segment_box` (axis-aligned box): the squared distance from the point p0 + t d to the
  box is sum_i e_i(t)^2, e_i the excess of coordinate i over the box's slab [lo_i, hi_i]; it is
  convex and piecewise quadratic in t with kinks where p0_i + t d_i meets lo_i or hi_i. Its
  slope g(t) = 2 sum_i d_i e_i(t) is non-decreasing and linear between kinks, so evaluating g at
  the kinks and the ends brackets the root between two neighbouring candidates, and one linear
  interpolation gives the exact minimiser (no iteration, no sort).
- :func:`vertical_segment_box`: a vertical segment (the column and the flange of a ZD130S) is a
  point in plan and an interval in height, so its distance to a box is sqrt(dxy^2 + dz^2).
- :func:`box_box`: the part is an oriented box, an obstacle an axis-aligned one. The closest
  points of two disjoint convex polyhedra can always be taken as vertex-face or edge-edge, so
  the distance is the least of (each edge of one box to the other box): 12 edges of the part
  against the obstacle with :func:`segment_box`, and 12 edges of the obstacle against the part
  in the part's own frame, where the part is axis-aligned. It is 0 when they overlap (an edge of
  one then meets the other, or one holds the other).

Two forms of each distance, side by side in this module: the vectorised ones above for whole
programs and a ``*_scalar`` twin below for one pair in plain floats (the online clearance
check, :class:`limits.clearance.RowDistances`). Neither is derived from the other: a numpy call
costs microseconds however small its arrays, and the vectorised forms select with ``np.where``
over a batch where the scalar ones branch and return early. Each twin is the same formulas in
the same evaluation order, so a change to a distance is made to both here, and
tests/limits/test_distances_scalar.py checks every twin against its vectorised form on seeded
random bodies (to 1e-9 mm).
"""

from __future__ import annotations

import math

import numpy as np

#: Segment lengths (squared, mm^2) under which a segment is taken as a point, and squared-sine
#: products under which two segments are parallel: far below any body of a robot cell.
_TINY = 1e-12


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # written out, not einsum: the same sum order for any batch shape, so one row alone and the
    # same row inside a program give the same bits (the online and whole-program forms agree)
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def segment_segment(p0, p1, q0, q1) -> np.ndarray:
    """Least distance (mm) between segments p0-p1 and q0-q1, endpoints (..., 3) in mm."""
    p0, p1, q0, q1 = (np.asarray(v, dtype=np.float64) for v in (p0, p1, q0, q1))
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, f = _dot(d1, d1), _dot(d2, d2), _dot(d2, r)
    c, b = _dot(d1, r), _dot(d1, d2)
    a_safe, e_safe = np.where(a > _TINY, a, 1.0), np.where(e > _TINY, e, 1.0)
    denom = a * e - b * b
    # closest point of line p to line q, clamped (s = 0 when parallel or p a point)
    s = np.where(denom > _TINY * a_safe * e_safe, np.clip((b * f - c * e) / np.where(denom > 0, denom, 1.0), 0, 1), 0.0)
    s = np.where(a > _TINY, s, 0.0)
    t = (b * s + f) / e_safe
    # t outside [0, 1]: clamp it and take p's closest point to that end of q
    s = np.where(t < 0.0, np.clip(-c / a_safe, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a_safe, 0.0, 1.0), s))
    s = np.where(a > _TINY, s, 0.0)
    t = np.where(e > _TINY, np.clip(t, 0.0, 1.0), 0.0)
    gap = r + s[..., None] * d1 - t[..., None] * d2
    least = _dot(gap, gap)
    # Nearly parallel segments make the line solution ill-conditioned (a e - b^2 cancels); their
    # closest points are then at or near an endpoint, so the four endpoint-to-segment distances,
    # each a well-conditioned projection, bound the result from above within round-off.
    for point, a0, step, step_sq in ((p0, q0, d2, e), (p1, q0, d2, e), (q0, p0, d1, a), (q1, p0, d1, a)):
        rel = point - a0
        u = np.clip(_dot(rel, step) / np.where(step_sq > _TINY, step_sq, 1.0), 0.0, 1.0)
        off = rel - u[..., None] * step
        least = np.minimum(least, _dot(off, off))
    return np.sqrt(least)


def point_box(p, lo, hi) -> np.ndarray:
    """Least distance (mm) from points (..., 3) to the axis-aligned box [lo, hi] (..., 3); 0 inside."""
    return box_gap(p, p, lo, hi)


def box_gap(lo1, hi1, lo2, hi2) -> np.ndarray:
    """Least distance (mm) between axis-aligned boxes [lo1, hi1] and [lo2, hi2] (..., 3); 0 if they meet."""
    lo1, hi1 = np.asarray(lo1, dtype=np.float64), np.asarray(hi1, dtype=np.float64)
    gap = np.maximum(np.maximum(lo2 - hi1, lo1 - hi2), 0.0)
    return np.sqrt(_dot(gap, gap))


def segment_box(p0, p1, lo, hi) -> np.ndarray:
    """Least distance (mm) from segments p0-p1 (..., 3) to axis-aligned boxes [lo, hi] (..., 3)."""
    p0, p1 = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    shape = np.broadcast_shapes(p0.shape, p1.shape, lo.shape, hi.shape)[:-1]
    # one coordinate at a time, the 8 candidates on the leading axis: numpy's inner loops then run
    # over the batch, not over 8 or 3 values, which costs several times less
    start = [np.broadcast_to(p0[..., i], shape) for i in range(3)]
    step = [np.broadcast_to(p1[..., i] - p0[..., i], shape) for i in range(3)]
    low = [np.broadcast_to(lo[..., i], shape) for i in range(3)]
    high = [np.broadcast_to(hi[..., i], shape) for i in range(3)]
    cand = np.empty((8,) + shape)
    cand[0], cand[1] = 0.0, 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(3):
            moving = step[i] != 0.0  # a coordinate that does not move has no kink
            cand[2 + i] = np.where(moving, (low[i] - start[i]) / step[i], 0.0)
            cand[5 + i] = np.where(moving, (high[i] - start[i]) / step[i], 0.0)
    np.clip(cand, 0.0, 1.0, out=cand)
    slope = np.zeros(cand.shape)  # g / 2 at each candidate
    for i in range(3):
        x = cand * step[i]
        x += start[i]
        excess = np.maximum(x - high[i], 0.0)
        excess += np.minimum(x - low[i], 0.0)
        excess *= step[i]
        slope += excess
    below, above = slope <= 0.0, slope >= 0.0
    t_lo = np.max(np.where(below, cand, -1.0), axis=0)
    g_lo = np.max(np.where(below, slope, -np.inf), axis=0)  # g is monotone: its value at t_lo
    t_hi = np.min(np.where(above, cand, 2.0), axis=0)
    g_hi = np.min(np.where(above, slope, np.inf), axis=0)
    span = g_hi - g_lo
    inside = (t_lo >= 0.0) & (t_hi <= 1.0) & (span > 0.0)
    t = np.where(inside, t_lo - g_lo * (t_hi - t_lo) / np.where(inside, span, 1.0), t_lo)
    t = np.where(t_hi > 1.0, 1.0, t)  # slope under 0 everywhere: the end p1 is closest
    t = np.where(t_lo < 0.0, 0.0, t)  # slope over 0 everywhere: the start p0 is closest
    total = np.zeros(shape)
    for i in range(3):
        x = start[i] + t * step[i]
        excess = np.maximum(x - high[i], 0.0) + np.minimum(x - low[i], 0.0)
        total += excess * excess
    return np.sqrt(total)


def vertical_segment_box(x, y, z0, z1, lo, hi) -> np.ndarray:
    """:func:`segment_box` for vertical segments: (x, y, z0)-(x, y, z1), each (...) mm, to [lo, hi].

    The distance splits into the gap of the point (x, y) to the box's footprint and the gap of
    the interval [z0, z1] to the box's z range: sqrt(dxy^2 + dz^2), no search.
    """
    x, y, z0, z1 = (np.asarray(v, dtype=np.float64) for v in (x, y, z0, z1))
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    gx = np.maximum(np.maximum(lo[..., 0] - x, x - hi[..., 0]), 0.0)
    gy = np.maximum(np.maximum(lo[..., 1] - y, y - hi[..., 1]), 0.0)
    gz = np.maximum(np.maximum(lo[..., 2] - np.maximum(z0, z1), np.minimum(z0, z1) - hi[..., 2]), 0.0)
    return np.sqrt(gx * gx + gy * gy + gz * gz)


#: Box corners in units of the half-sizes, and the 12 edges as corner index pairs.
_CORNERS = np.array([[i, j, k] for i in (-1.0, 1.0) for j in (-1.0, 1.0) for k in (-1.0, 1.0)])
_EDGES = np.array([(a, b) for a in range(8) for b in range(a + 1, 8)
                   if np.count_nonzero(_CORNERS[a] != _CORNERS[b]) == 1])


def box_box(center, axes, half, lo, hi) -> np.ndarray:
    """Least distance (mm) between oriented boxes and axis-aligned boxes.

    center (..., 3) mm; axes (..., 3, 3), rows the box's orthonormal axes in the common frame;
    half (..., 3) mm the half-sizes along those axes; lo, hi (..., 3) mm the axis-aligned box.
    """
    center, axes, half = (np.asarray(v, dtype=np.float64) for v in (center, axes, half))
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    scaled = _CORNERS * half[..., None, :]  # (..., 8, 3) corners in the box's own frame
    corners = center[..., None, :] + sum(scaled[..., k, None] * axes[..., None, k, :] for k in range(3))
    own_edges = segment_box(corners[..., _EDGES[:, 0], :], corners[..., _EDGES[:, 1], :],
                            lo[..., None, :], hi[..., None, :])
    # the axis-aligned box's edges in the oriented box's frame, where that one is [-half, half]
    mid, size = (lo + hi) / 2.0, (hi - lo) / 2.0
    other = mid[..., None, :] + _CORNERS * size[..., None, :] - center[..., None, :]
    other_local = np.stack([_dot(other, axes[..., None, k, :]) for k in range(3)], axis=-1)
    other_edges = segment_box(other_local[..., _EDGES[:, 0], :], other_local[..., _EDGES[:, 1], :],
                              -half[..., None, :], half[..., None, :])
    return np.minimum(own_edges.min(axis=-1), other_edges.min(axis=-1))


def level_box_box(center, along, half, lo, hi) -> np.ndarray:
    """:func:`box_box` for level oriented boxes: axes (along, across, up) with ``along`` horizontal.

    center (..., 3) mm; along (..., 2) the unit x, y of the first axis; half (..., 3) mm along
    (along, across, up); lo, hi (..., 3) mm the axis-aligned box. Both boxes are then vertical
    prisms, so the distance is sqrt(dz^2 + dxy^2): dz the gap of their z intervals, dxy the
    distance of their footprints, two rectangles, which for disjoint convex polygons is the least
    of each one's corners to the other (0 when no axis of either separates them).
    """
    center, along, half = (np.asarray(v, dtype=np.float64) for v in (center, along, half))
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    ux, uy = along[..., 0], along[..., 1]
    wx, wy = -uy, ux  # across: the up axis cross along
    hl, hw, hh = half[..., 0], half[..., 1], half[..., 2]
    cx, cy = center[..., 0], center[..., 1]
    dz = np.maximum(np.maximum(lo[..., 2] - (center[..., 2] + hh), (center[..., 2] - hh) - hi[..., 2]), 0.0)
    # the footprints overlap when neither the x, y axes nor along, across separate them
    ext_x, ext_y = hl * np.abs(ux) + hw * np.abs(wx), hl * np.abs(uy) + hw * np.abs(wy)
    mx, my = (lo[..., 0] + hi[..., 0]) / 2.0 - cx, (lo[..., 1] + hi[..., 1]) / 2.0 - cy
    sx, sy = (hi[..., 0] - lo[..., 0]) / 2.0, (hi[..., 1] - lo[..., 1]) / 2.0
    overlap = ((np.abs(mx) <= ext_x + sx) & (np.abs(my) <= ext_y + sy)
               & (np.abs(mx * ux + my * uy) <= hl + sx * np.abs(ux) + sy * np.abs(uy))
               & (np.abs(mx * wx + my * wy) <= hw + sx * np.abs(wx) + sy * np.abs(wy)))
    least = np.full(np.broadcast_shapes(cx.shape, lo[..., 0].shape), np.inf)
    for a in (-1.0, 1.0):
        for b in (-1.0, 1.0):
            # a corner of the part's footprint against the obstacle's
            px, py = cx + a * hl * ux + b * hw * wx, cy + a * hl * uy + b * hw * wy
            gx = np.maximum(np.maximum(lo[..., 0] - px, px - hi[..., 0]), 0.0)
            gy = np.maximum(np.maximum(lo[..., 1] - py, py - hi[..., 1]), 0.0)
            least = np.minimum(least, gx * gx + gy * gy)
            # a corner of the obstacle's footprint against the part's, in the part's frame
            qx, qy = mx + a * sx, my + b * sy
            lu, lw = qx * ux + qy * uy, qx * wx + qy * wy
            gu, gw = np.maximum(np.abs(lu) - hl, 0.0), np.maximum(np.abs(lw) - hw, 0.0)
            least = np.minimum(least, gu * gu + gw * gw)
    dxy_sq = np.where(overlap, 0.0, least)
    return np.sqrt(dxy_sq + dz * dz)


# --- the scalar forms: one pair of bodies, plain floats ------------------------------------------
#
# The online loop checks one row per control cycle; a numpy call costs a few microseconds however
# small its arrays, so there each distance is plain float arithmetic on 3-tuples (mm). Every
# function below is the vectorised one above written for one pair, with the same formulas in the
# same evaluation order (tests/limits/test_distances_scalar.py checks them equal to 1e-9 mm).

def _clip01(x: float) -> float:
    return 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)


def _point_segment_sq(px, py, pz, ax, ay, az, dx, dy, dz, step_sq) -> float:
    """Squared distance from a point to the segment a + u d, u in [0, 1] (mm^2)."""
    rx, ry, rz = px - ax, py - ay, pz - az
    u = _clip01((rx * dx + ry * dy + rz * dz) / (step_sq if step_sq > _TINY else 1.0))
    ox, oy, oz = rx - u * dx, ry - u * dy, rz - u * dz
    return ox * ox + oy * oy + oz * oz


def segment_segment_scalar(p0: tuple, p1: tuple, q0: tuple, q1: tuple) -> float:
    """:func:`segment_segment` for one pair: endpoints as (x, y, z) in mm; the distance in mm."""
    p0x, p0y, p0z = p0
    q0x, q0y, q0z = q0
    d1x, d1y, d1z = p1[0] - p0x, p1[1] - p0y, p1[2] - p0z
    d2x, d2y, d2z = q1[0] - q0x, q1[1] - q0y, q1[2] - q0z
    rx, ry, rz = p0x - q0x, p0y - q0y, p0z - q0z
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    c = d1x * rx + d1y * ry + d1z * rz
    b = d1x * d2x + d1y * d2y + d1z * d2z
    p_long = a > _TINY
    a_safe, e_safe = a if p_long else 1.0, e if e > _TINY else 1.0
    denom = a * e - b * b
    s = _clip01((b * f - c * e) / (denom if denom > 0 else 1.0)) if denom > _TINY * a_safe * e_safe else 0.0
    if not p_long:
        s = 0.0
    t = (b * s + f) / e_safe
    if t < 0.0:
        s = _clip01(-c / a_safe) if p_long else 0.0
    elif t > 1.0:
        s = _clip01((b - c) / a_safe) if p_long else 0.0
    t = _clip01(t) if e > _TINY else 0.0
    gx, gy, gz = rx + s * d1x - t * d2x, ry + s * d1y - t * d2y, rz + s * d1z - t * d2z
    least = gx * gx + gy * gy + gz * gz
    # the four endpoint-to-segment distances, as in the vectorised form (nearly parallel segments)
    for px, py, pz, ax, ay, az, dx, dy, dz, sq in (
            (p0x, p0y, p0z, q0x, q0y, q0z, d2x, d2y, d2z, e), (p1[0], p1[1], p1[2], q0x, q0y, q0z, d2x, d2y, d2z, e),
            (q0x, q0y, q0z, p0x, p0y, p0z, d1x, d1y, d1z, a), (q1[0], q1[1], q1[2], p0x, p0y, p0z, d1x, d1y, d1z, a)):
        least = min(least, _point_segment_sq(px, py, pz, ax, ay, az, dx, dy, dz, sq))
    return math.sqrt(least)


def segment_box_scalar(p0: tuple, p1: tuple, lo: tuple, hi: tuple) -> float:
    """:func:`segment_box` for one segment p0-p1 and one axis-aligned box [lo, hi], (x, y, z) in mm."""
    sx, sy, sz = p0
    dx, dy, dz = p1[0] - sx, p1[1] - sy, p1[2] - sz
    lx, ly, lz = lo
    hx, hy, hz = hi
    cand = [0.0, 1.0]
    for s, d, low, high in ((sx, dx, lx, hx), (sy, dy, ly, hy), (sz, dz, lz, hz)):
        if d != 0.0:  # a coordinate that does not move has no kink
            cand.append(_clip01((low - s) / d))
            cand.append(_clip01((high - s) / d))
    t_lo, g_lo, t_hi, g_hi = -1.0, -math.inf, 2.0, math.inf
    for c in cand:
        # g / 2 at the candidate, non-decreasing in t; each excess is max(x - hi, 0) + min(x - lo, 0)
        x, y, z = c * dx + sx, c * dy + sy, c * dz + sz
        g = (((x - hx if x > hx else 0.0) + (x - lx if x < lx else 0.0)) * dx
             + ((y - hy if y > hy else 0.0) + (y - ly if y < ly else 0.0)) * dy
             + ((z - hz if z > hz else 0.0) + (z - lz if z < lz else 0.0)) * dz)
        if g <= 0.0:
            if c > t_lo:
                t_lo = c
            if g > g_lo:
                g_lo = g
        if g >= 0.0:
            if c < t_hi:
                t_hi = c
            if g < g_hi:
                g_hi = g
    span = g_hi - g_lo
    t = t_lo - g_lo * (t_hi - t_lo) / span if (t_lo >= 0.0 and t_hi <= 1.0 and span > 0.0) else t_lo
    if t_hi > 1.0:
        t = 1.0  # slope under 0 everywhere: the end p1 is closest
    if t_lo < 0.0:
        t = 0.0  # slope over 0 everywhere: the start p0 is closest
    x, y, z = sx + t * dx, sy + t * dy, sz + t * dz
    ex = (x - hx if x > hx else 0.0) + (x - lx if x < lx else 0.0)
    ey = (y - hy if y > hy else 0.0) + (y - ly if y < ly else 0.0)
    ez = (z - hz if z > hz else 0.0) + (z - lz if z < lz else 0.0)
    return math.sqrt(ex * ex + ey * ey + ez * ez)


def vertical_segment_box_scalar(x: float, y: float, z0: float, z1: float, lo: tuple, hi: tuple) -> float:
    """:func:`vertical_segment_box` for one vertical segment (x, y, z0)-(x, y, z1) and one box, mm."""
    gx = max(max(lo[0] - x, x - hi[0]), 0.0)
    gy = max(max(lo[1] - y, y - hi[1]), 0.0)
    gz = max(max(lo[2] - max(z0, z1), min(z0, z1) - hi[2]), 0.0)
    return math.sqrt(gx * gx + gy * gy + gz * gz)


_CORNERS_SCALAR = tuple(tuple(float(v) for v in c) for c in _CORNERS)
_EDGES_SCALAR = tuple((int(a), int(b)) for a, b in _EDGES)


def _box_corners(center: tuple, axes: tuple, half: tuple) -> list[tuple]:
    """The 8 corners (mm) of the box ``center + sum_k c_k half_k axes_k``, c_k = +-1."""
    out = []
    for c in _CORNERS_SCALAR:
        s0, s1, s2 = c[0] * half[0], c[1] * half[1], c[2] * half[2]
        out.append(tuple(center[i] + (((0 + s0 * axes[0][i]) + s1 * axes[1][i]) + s2 * axes[2][i]) for i in range(3)))
    return out


def _edges_to_box(corners: list[tuple], lo: tuple, hi: tuple) -> float:
    """Least :func:`segment_box_scalar` over the box's 12 edges: nearest bounds first, and an edge
    whose bounds are already as far as the best found is skipped (its distance cannot be less)."""
    order = []
    for a, b in _EDGES_SCALAR:
        p, q = corners[a], corners[b]
        gap = 0.0
        for i in range(3):
            g = max(lo[i] - max(p[i], q[i]), min(p[i], q[i]) - hi[i], 0.0)
            gap += g * g
        order.append((gap, a, b))
    order.sort()
    least = math.inf
    for gap, a, b in order:
        if gap >= least * least:
            break
        least = min(least, segment_box_scalar(corners[a], corners[b], lo, hi))
    return least


def box_box_scalar(center: tuple, axes: tuple, half: tuple, lo: tuple, hi: tuple) -> float:
    """:func:`box_box` for one oriented box (center, rows of ``axes``, ``half``) and one
    axis-aligned box [lo, hi]; every vector (x, y, z), mm."""
    own = _edges_to_box(_box_corners(center, axes, half), lo, hi)
    mid = tuple((lo[i] + hi[i]) / 2.0 for i in range(3))
    size = tuple((hi[i] - lo[i]) / 2.0 for i in range(3))
    local = []
    for c in _CORNERS_SCALAR:
        o = tuple(mid[i] + c[i] * size[i] - center[i] for i in range(3))
        local.append(tuple(o[0] * axes[k][0] + o[1] * axes[k][1] + o[2] * axes[k][2] for k in range(3)))
    return min(own, _edges_to_box(local, tuple(-h for h in half), half))


def level_box_box_scalar(center: tuple, along: tuple, half: tuple, lo: tuple, hi: tuple) -> float:
    """:func:`level_box_box` for one level oriented box and one axis-aligned box (mm; ``along``
    the unit x, y of the box's first axis)."""
    ux, uy = along
    wx, wy = -uy, ux
    hl, hw, hh = half
    cx, cy, cz = center
    dz = max(max(lo[2] - (cz + hh), (cz - hh) - hi[2]), 0.0)
    ext_x, ext_y = hl * abs(ux) + hw * abs(wx), hl * abs(uy) + hw * abs(wy)
    mx, my = (lo[0] + hi[0]) / 2.0 - cx, (lo[1] + hi[1]) / 2.0 - cy
    sx, sy = (hi[0] - lo[0]) / 2.0, (hi[1] - lo[1]) / 2.0
    if (abs(mx) <= ext_x + sx and abs(my) <= ext_y + sy
            and abs(mx * ux + my * uy) <= hl + sx * abs(ux) + sy * abs(uy)
            and abs(mx * wx + my * wy) <= hw + sx * abs(wx) + sy * abs(wy)):
        return math.sqrt(0.0 + dz * dz)
    least = math.inf
    for a in (-1.0, 1.0):
        for b in (-1.0, 1.0):
            px, py = cx + a * hl * ux + b * hw * wx, cy + a * hl * uy + b * hw * wy
            gx = max(max(lo[0] - px, px - hi[0]), 0.0)
            gy = max(max(lo[1] - py, py - hi[1]), 0.0)
            least = min(least, gx * gx + gy * gy)
            qx, qy = mx + a * sx, my + b * sy
            lu, lw = qx * ux + qy * uy, qx * wx + qy * wy
            gu, gw = max(abs(lu) - hl, 0.0), max(abs(lw) - hw, 0.0)
            least = min(least, gu * gu + gw * gw)
    return math.sqrt(least + dz * dz)
