"""Station clearance: least distances between the two arms, the carried part and the obstacles.

Bodies (cell-format contract, "Station constraints"): each arm is the chain of capsules of
:mod:`limits.geometry`; the part is a box centred on the TCP-TCP segment, its length that
segment's, its width across it and horizontal, its height the third axis (vertical when the two
TCPs are level, as a carried part is); obstacles are axis-aligned boxes in task frame ZA. At every
sample the pairs measured are: arm A - arm B; each arm - each obstacle; the part - each obstacle
(the part's contact with the two flanges it is held by is not a collision, so part - arm is not
a pair). A pair's distance is the least over its bodies (capsule-capsule, capsule-box, box-box,
:mod:`limits.distances`); a distance under the clearance is a :class:`ClearanceFinding`.

Exact near, clipped far: a broad phase of axis-aligned bounds (each body against the other
whole arm, on both sides; each body against an obstacle; the part's bounds) proves most body
pairs of most rows to be at or beyond the horizon ``clearance + CLEARANCE_EXACT_BAND_MM``, and the closed
forms run only on the rest. Every distance is reported as min(true distance, horizon): exact
under the horizon, the horizon itself where the truth is at or beyond it. Findings, first
times and peaks are therefore exact, and a plot shows the true curve up to the horizon.

Why numpy and not a collision library, by measurement (``python benchmarks/clearance_bench.py
--vs-coal``, this machine, 2 cores shared with other jobs): coal 3.0.3 (the maintained FCL),
one ``coal.distance`` call per capsule-box pair from Python, costs 7 to 10 us a call, so the
16 moving arm-obstacle capsule pairs of the paper's Table 2 cell with two obstacles (23 282
samples, 372 512 calls) take 2.6 to 3.9 s before arm-arm and the part; the whole check here
takes 40 ms (``clearance_check_ms``, median; 55 to 85 ms under heavy load) and agrees with coal within 3e-4 mm.
coal's strengths, meshes and broad-phase trees over many objects, are not needed for a dozen
capsules and boxes whose distances have closed forms, and numpy keeps the dependency list as
it is.

Two forms, one rule: :func:`clearance_findings` for a whole program calls the vectorised
:func:`station_distances`; :class:`ClearanceStepper`, one row per control cycle, calls
:class:`RowDistances`, the same bodies, broad phase and closed forms in plain floats (a numpy
call costs microseconds however small its arrays; one row in numpy cost ~4 ms, in floats it is
tens of microseconds). Both give min(true distance, horizon) of each pair, depending only on the
row, so they agree to round-off (tested to 1e-9 mm on seeded random rows; on the rows tested
they agree bit for bit, the formulas being written in the same order).
"""

from __future__ import annotations

import math
from array import array
from dataclasses import dataclass

import numpy as np

from coordmotion.limits.checks import Violation
from coordmotion.limits.distances import (box_box, box_box_scalar, level_box_box, level_box_box_scalar, segment_box,
                              segment_box_scalar, segment_segment, segment_segment_scalar, vertical_segment_box,
                              vertical_segment_box_scalar)
from coordmotion.limits.geometry import ArmGeometry, arm_segments_by_coordinate
from coordmotion.limits.models import Links
from coordmotion.limits.tolerances import CLEARANCE_BOUND_SLACK_MM, CLEARANCE_EXACT_BAND_MM, LEVEL_PART_SINE

#: Body pairs per block of the closed forms: their (8, block) temporaries stay in the CPU cache.
_BLOCK = 4096
_RAD_PER_DEG = math.pi / 180.0
#: A TCP-TCP segment whose horizontal part (a sine) is under this is vertical: any horizontal
#: direction is then across it.
_VERTICAL_SINE = 1e-9
#: Rows per block of :func:`clearance_violations` (its temporaries stay a few MB whatever the run).
_ROWS_BLOCK = 4096
#: :func:`clearance_violations` measures every this many rows, and between two of them only where a
#: pair may come near. An interval is proven clear while its motion bound stays under
#: 2 (horizon - clearance) = 200 mm, so the skip holds up to ~1.5 mm a row here. By measurement
#: (paper cell, raw run and program, interleaved, load ~1.3): 1.9 ms at 32, 1.2 at 64, 0.77 at
#: 128, 0.68 at 256, 10.4 measuring every row; 128 is within 0.1 ms of 256 and leaves twice the
#: motion per row (the paper cell moves ~0.6 mm a row, 75 mm an interval).
_SKIP_ROWS = 128
#: Intervals of _SKIP_ROWS rows per chunk of :func:`clearance_violations`.
_SKIP_INTERVALS = 256


@dataclass(frozen=True)
class Obstacle:
    """An axis-aligned box in task frame ZA: its name and corners min/max (3,) in mm."""

    name: str
    min_mm: np.ndarray
    max_mm: np.ndarray

    def __post_init__(self):
        lo, hi = np.asarray(self.min_mm, dtype=np.float64), np.asarray(self.max_mm, dtype=np.float64)
        if lo.shape != (3,) or hi.shape != (3,) or not (np.isfinite(lo).all() and np.isfinite(hi).all()):
            raise ValueError(f"obstacle {self.name!r}: expected finite min and max of 3 values in mm")
        if not (lo < hi).all():
            raise ValueError(f"obstacle {self.name!r}: expected min < max on every axis, got {lo} and {hi}")
        object.__setattr__(self, "min_mm", lo)
        object.__setattr__(self, "max_mm", hi)


@dataclass(frozen=True)
class PartBox:
    """The carried part's cross-section in mm: width horizontal across the TCP-TCP segment, height."""

    width_mm: float
    height_mm: float


@dataclass(frozen=True)
class ArmPlacement:
    """One arm in the station: its links, capsule radii and base frame in ZA (4x4, mm)."""

    links: Links
    geometry: ArmGeometry
    base2za: np.ndarray


@dataclass(frozen=True)
class Station:
    """What clearance is checked against: both arms, the part (or None), obstacles, the clearance (mm)."""

    arm_a: ArmPlacement
    arm_b: ArmPlacement
    obstacles: tuple[Obstacle, ...] = ()
    part: PartBox | None = None
    clearance_mm: float = 50.0

    @property
    def pairs(self) -> tuple[tuple[str | None, str], ...]:
        """The measured pairs (robot, against), in the column order of the distance arrays."""
        out: list[tuple[str | None, str]] = [("A", "B")]
        for ob in self.obstacles:
            out += [("A", f"obstacle:{ob.name}"), ("B", f"obstacle:{ob.name}")]
            if self.part is not None:
                out.append((None, f"obstacle:{ob.name}"))
        return tuple(out)

    @property
    def horizon_mm(self) -> float:
        """Distances are reported as min(true distance, this) (mm)."""
        return self.clearance_mm + CLEARANCE_EXACT_BAND_MM


@dataclass(frozen=True)
class ClearanceFinding:
    """A pair closer than the clearance: robot "A"/"B" (None: the part), against "B" or
    "obstacle:<name>", the first time under the clearance (s), the least distance (mm, at or
    under 0 when the bodies touch or overlap) and the clearance (mm)."""

    robot: str | None
    against: str
    t_first: float
    peak_mm: float
    limit_mm: float

    def violation(self) -> Violation:
        """This finding as the checker's :class:`Violation` (kind "clearance")."""
        return Violation(self.robot, None, "clearance", self.t_first, self.peak_mm, self.limit_mm, against=self.against)

    def as_dict(self) -> dict:
        return {"robot": self.robot, "joint": None, "kind": "clearance", "against": self.against,
                "t_first": round(self.t_first, 9), "peak": float(self.peak_mm), "limit": float(self.limit_mm)}


@dataclass(frozen=True)
class ClearanceResult:
    """Findings, and per pair the least distance at every sample for a plot.

    ``pairs`` as :attr:`Station.pairs`; ``distance_mm`` (N, P) float64 in mm, column p for
    pair p: min(true distance, ``horizon_mm``); ``findings`` in pair order.
    """

    pairs: tuple[tuple[str | None, str], ...]
    distance_mm: np.ndarray
    findings: tuple[ClearanceFinding, ...]
    horizon_mm: float


def station_distances(station: Station, joints_deg: np.ndarray) -> np.ndarray:
    """Least distance of every pair at every row: (N, P) in mm for joint rows (N, 8) in deg.

    Rows are A.jt1..A.jt4, B.jt1..B.jt4 (the program's joint columns); columns as
    :attr:`Station.pairs`; each value min(true distance, :attr:`Station.horizon_mm`), at or
    under 0 where bodies touch or overlap.
    """
    q = np.asarray(joints_deg, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 8:
        raise ValueError(f"expected joint rows of shape (N, 8) in deg, got {q.shape}")
    horizon = station.horizon_mm
    seg_a = arm_segments_by_coordinate(station.arm_a.links, q[:, :4], station.arm_a.base2za)  # (K, 2, 3, N)
    seg_b = arm_segments_by_coordinate(station.arm_b.links, q[:, 4:], station.arm_b.base2za)
    r_a, r_b = station.arm_a.geometry.radii_mm, station.arm_b.geometry.radii_mm
    bounds_a, bounds_b = _bounds(seg_a), _bounds(seg_b)
    columns = [_arm_arm(seg_a, bounds_a, r_a, seg_b, bounds_b, r_b, horizon)]
    part = _part_frame(seg_a, seg_b, station.part) if station.part is not None else None
    for ob in station.obstacles:
        columns.append(_arm_box(seg_a, bounds_a, r_a, ob, horizon))
        columns.append(_arm_box(seg_b, bounds_b, r_b, ob, horizon))
        if part is not None:
            columns.append(_part_box(part, ob, horizon))
    return np.column_stack(columns)


def _bounds(seg: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Axis-aligned bounds of segments (K, 2, 3, N): per coordinate x, y, z, lo and hi (K, N), mm."""
    return ([np.minimum(seg[:, 0, i], seg[:, 1, i]) for i in range(3)],
            [np.maximum(seg[:, 0, i], seg[:, 1, i]) for i in range(3)])


def _near(lo1, hi1, lo2, hi2, reach) -> np.ndarray:
    """Whether boxes given as per-coordinate lists of corners (broadcasting, mm) are nearer than
    ``reach`` (mm): the broad phase's test, on squared gaps (no square root)."""
    total = None
    for i in range(3):
        g = np.subtract(lo2[i], hi1[i])
        np.maximum(g, np.subtract(lo1[i], hi2[i]), out=g)
        np.maximum(g, 0.0, out=g)
        g *= g
        if total is None:
            total = g
        else:
            total += g
    return total < np.square(reach)


def _exact_where(shape: tuple, candidates: np.ndarray, exact_of, horizon: float) -> np.ndarray:
    """Distances (``shape``) clipped at ``horizon``: ``exact_of`` on the flat indices ``candidates``
    (those a broad phase could not prove to be at or beyond the horizon), the horizon elsewhere."""
    out = np.full(shape, horizon)
    for first in range(0, candidates.size, _BLOCK):
        idx = candidates[first:first + _BLOCK]
        out.flat[idx] = np.minimum(exact_of(idx), horizon)
    return out


def _whole(bounds, radius: float):
    """The bounds (1, N) of a whole arm per coordinate, grown by ``radius``."""
    lo, hi = bounds
    return [v.min(axis=0, keepdims=True) - radius for v in lo], [v.max(axis=0, keepdims=True) + radius for v in hi]


def _arm_arm(seg_a, bounds_a, r_a, seg_b, bounds_b, r_b, horizon: float) -> np.ndarray:
    """Arm A - arm B: least capsule distance per row (N,), clipped at the horizon."""
    # broad phase: a body pair can come near only where each body comes near the other whole arm
    # (2 K tests a row, not K^2)
    near_a = _near(*bounds_a, *_whole(bounds_b, r_b.max()), horizon + r_a[:, None])  # (K, N)
    near_b = _near(*bounds_b, *_whole(bounds_a, r_a.max()), horizon + r_b[:, None])
    n, k = seg_a.shape[-1], r_a.size
    candidates = np.flatnonzero(near_a[:, None, :] & near_b[None, :, :])  # of (K, K, N) body pairs
    if candidates.size == 0:
        return np.full(n, horizon)
    radii = r_a[:, None] + r_b[None, :]

    def exact_of(idx):
        i, j, row = np.unravel_index(idx, (k, k, n))
        pa, pb = seg_a[i, :, :, row], seg_b[j, :, :, row]  # (B, 2, 3)
        return segment_segment(pa[:, 0], pa[:, 1], pb[:, 0], pb[:, 1]) - radii[i, j]

    return _exact_where((k * k, n), candidates, exact_of, horizon).min(axis=0)


def _arm_box(seg, bounds, radii, ob: Obstacle, horizon: float) -> np.ndarray:
    """An arm - an obstacle: least capsule distance per row (N,), clipped at the horizon."""
    n, k = seg.shape[-1], radii.size
    candidates = np.flatnonzero(_near(*bounds, ob.min_mm, ob.max_mm, horizon + radii[:, None]))  # of (K, N)
    if candidates.size == 0:
        return np.full(n, horizon)

    def exact_of(idx):
        i, row = np.unravel_index(idx, (k, n))
        s = seg[i, :, :, row]  # (B, 2, 3)
        # the column and the flange are vertical (their ends share x and y exactly, as
        # base2za turns about z only): the cheap closed form; the other bodies the general one
        up = (s[:, 0, 0] == s[:, 1, 0]) & (s[:, 0, 1] == s[:, 1, 1])
        out = np.empty(idx.size)
        v = s[up]
        out[up] = vertical_segment_box(v[:, 0, 0], v[:, 0, 1], v[:, 0, 2], v[:, 1, 2], ob.min_mm, ob.max_mm)
        g = s[~up]
        out[~up] = segment_box(g[:, 0], g[:, 1], ob.min_mm, ob.max_mm)
        return out - radii[i]

    return _exact_where((k, n), candidates, exact_of, horizon).min(axis=0)


@dataclass(frozen=True)
class _PartFrame:
    centre: np.ndarray  # (N, 3) mm, ZA
    axes: np.ndarray  # (N, 3, 3) rows: along the segment, across it (horizontal), the third
    half: np.ndarray  # (N, 3) mm


def _part_frame(seg_a: np.ndarray, seg_b: np.ndarray, part: PartBox) -> _PartFrame:
    """The part box of each row from the TCPs (the flanges' ends, (K, 2, 3, N) segments) in ZA."""
    tcp_a, tcp_b = seg_a[-1, 1].T, seg_b[-1, 1].T  # (N, 3)
    ux, uy, uz = (seg_b[-1, 1, i] - seg_a[-1, 1, i] for i in range(3))
    length = np.sqrt(ux * ux + uy * uy + uz * uz)
    scale = 1.0 / np.where(length > 0.0, length, 1.0)
    ux, uy, uz = ux * scale, uy * scale, uz * scale
    flat = np.sqrt(ux * ux + uy * uy)  # |z x u|: across = z x u, horizontal
    vertical = flat < _VERTICAL_SINE  # a segment straight up: any horizontal direction is across it
    inv = 1.0 / np.where(vertical, 1.0, flat)
    wx, wy = np.where(vertical, 0.0, -uy * inv), np.where(vertical, 1.0, ux * inv)
    axes = np.empty((len(length), 3, 3))
    axes[:, 0, 0], axes[:, 0, 1], axes[:, 0, 2] = ux, uy, uz
    axes[:, 1, 0], axes[:, 1, 1], axes[:, 1, 2] = wx, wy, 0.0
    axes[:, 2, 0], axes[:, 2, 1], axes[:, 2, 2] = -uz * wy, uz * wx, ux * wy - uy * wx  # u x across
    half = np.empty((len(length), 3))
    half[:, 0], half[:, 1], half[:, 2] = length / 2.0, part.width_mm / 2.0, part.height_mm / 2.0
    return _PartFrame(0.5 * (tcp_a + tcp_b), axes, half)


def part_corners(station: Station, joints_deg: np.ndarray) -> np.ndarray:
    """The carried part's 8 corners at each joint row (N, 8) [deg]: (N, 8, 3) in mm in ZA, the box
    the checker measures (for a picture of its footprint); ``station.part`` must not be None."""
    q = np.asarray(joints_deg, dtype=np.float64)
    seg_a = arm_segments_by_coordinate(station.arm_a.links, q[:, :4], station.arm_a.base2za)
    seg_b = arm_segments_by_coordinate(station.arm_b.links, q[:, 4:], station.arm_b.base2za)
    part = _part_frame(seg_a, seg_b, station.part)
    signs = np.array([[i, j, k] for i in (-1.0, 1.0) for j in (-1.0, 1.0) for k in (-1.0, 1.0)])  # (8, 3)
    # corner c = centre + sum_k sign_ck half_k axis_k
    return part.centre[:, None, :] + np.einsum("ck,nk,nkd->ncd", signs, part.half, part.axes)


def _part_box(part: _PartFrame, ob: Obstacle, horizon: float) -> np.ndarray:
    """The part - an obstacle: box distance per row (N,), clipped at the horizon."""
    reach = np.abs(part.axes[:, 0]) * part.half[:, 0:1] + np.abs(part.axes[:, 1]) * part.half[:, 1:2] \
        + np.abs(part.axes[:, 2]) * part.half[:, 2:3]  # half-sizes of the part's axis-aligned bounds
    lo, hi = list((part.centre - reach).T), list((part.centre + reach).T)
    level = np.abs(part.axes[:, 0, 2]) < LEVEL_PART_SINE
    candidates = np.flatnonzero(_near(lo, hi, ob.min_mm, ob.max_mm, horizon))

    def exact_of(idx):
        out = np.empty(idx.size)
        flat = level[idx]
        i = idx[flat]
        out[flat] = level_box_box(part.centre[i], part.axes[i, 0, :2], part.half[i], ob.min_mm, ob.max_mm)
        i = idx[~flat]
        out[~flat] = box_box(part.centre[i], part.axes[i], part.half[i], ob.min_mm, ob.max_mm)
        return out

    return _exact_where(part.centre.shape[:1], candidates, exact_of, horizon)


# --- the scalar form: one row, plain floats (the online loop) -----------------------------------
#
# A numpy call costs microseconds however small its arrays, and one row is a few dozen bodies, so
# the online form is plain float arithmetic: the same bodies, broad phase and closed forms (the
# scalar forms of limits.distances) as the vectorised one above. Bounds are flat 6-tuples
# (lo x, y, z, hi x, y, z) in mm.

def _bounds6(p: tuple, q: tuple) -> tuple:
    """Axis-aligned bounds of the segment p-q (mm)."""
    px, py, pz = p
    qx, qy, qz = q
    return (px if px < qx else qx, py if py < qy else qy, pz if pz < qz else qz,
            px if px > qx else qx, py if py > qy else qy, pz if pz > qz else qz)


def _gap_sq(b: tuple, o: tuple) -> float:
    """Squared gap (mm^2) between two bounds: 0 where they overlap; never more than the squared
    distance of any two bodies inside them (the broad phase's test, as :func:`_near`)."""
    total = 0.0
    for i in (0, 1, 2):
        g = o[i] - b[i + 3]  # at most one of the two gaps is positive (lo <= hi)
        if g > 0.0:
            total += g * g
        else:
            g = b[i] - o[i + 3]
            if g > 0.0:
                total += g * g
    return total


def _mm_per_rad(links: Links) -> tuple[float, float, float]:
    """How far (mm) a body point can move per radian of JT1, JT2, JT3: JT1 turns every point
    about the column's axis, at most the arm's reach from it (a chord is under its arc); JT2
    swings the elbow on l1 and carries the rest along; JT3 (from the horizontal, the
    parallelogram) swings the wrist on l2 and carries the wrist and flange along."""
    l1, l2, l3, l5 = (float(v) for v in (links.l1, links.l2, links.l3, links.l5))
    return (abs(l3) + l1 + l2 + l5, l1, l2)


def _motion_mm(mm_per_rad: tuple, d1, d2, d3):
    """The most any point of an arm's bodies can move (mm) for joint turns d1, d2, d3 (deg) of
    JT1..JT3 (JT4 turns the flange about its own axis, which moves no capsule): floats or arrays
    alike, so the online odometer and the whole-program skip share one bound (a capsule's
    distance to anything changes by no more than its segment's points move)."""
    m1, m2, m3 = mm_per_rad
    return (m1 * abs(d1) + m2 * abs(d2) + m3 * abs(d3)) * _RAD_PER_DEG


class _ArmRow:
    """One arm's capsules for one joint row in plain floats: the chain of
    :func:`limits.geometry.arm_points_in_plane` placed by ``base2za``, with the formulas and
    evaluation order of :func:`limits.geometry.arm_segments_by_coordinate` (mm, deg)."""

    def __init__(self, placement: ArmPlacement):
        links = placement.links
        self.l1, self.l2, self.l3, self.l4, self.l5, self.l6 = (float(v) for v in (
            links.l1, links.l2, links.l3, links.l4, links.l5, links.l6))
        self.m = tuple(float(v) for v in placement.base2za[:3, :4].ravel())
        self.radii = tuple(float(v) for v in placement.geometry.radii_mm)
        self.r_max = max(self.radii)
        self.mm_per_rad = _mm_per_rad(links)
        # the column does not move: its segment and bounds are those of any row
        foot, top = self._place(0.0, 0.0, 1.0, 0.0), self._place(0.0, self.l4, 1.0, 0.0)
        self.column = (foot, top)
        self.column_bounds = _bounds6(foot, top)

    def _place(self, r: float, z: float, c1: float, s1: float) -> tuple:
        """A point (r, z) of the arm plane at azimuth cos/sin (c1, s1), in ZA (mm)."""
        m = self.m
        x, y = r * c1, r * s1
        return (m[0] * x + m[1] * y + m[2] * z + m[3], m[4] * x + m[5] * y + m[6] * z + m[7],
                m[8] * x + m[9] * y + m[10] * z + m[11])

    def bodies(self, jt1: float, jt2: float, jt3: float) -> tuple[list, list]:
        """The bodies' (start, end) points in ZA and their bounds, in the order of
        :data:`limits.geometry.BODIES`, for joints in deg."""
        q1, q2, q3 = math.radians(jt1), math.radians(jt2), math.radians(jt3)
        r3 = self.l3 + self.l1 * math.sin(q2)  # elbow: lower arm from the vertical
        z3 = self.l4 + self.l1 * math.cos(q2)
        r4 = r3 + self.l2 * math.cos(q3)  # wrist point: upper arm from the horizontal
        z4 = z3 + self.l2 * math.sin(q3)
        r5 = r4 + self.l5
        c1, s1 = math.cos(q1), math.sin(q1)
        m0, m1, m2, m3, m4, m5, m6, m7, m8, m9, m10, m11 = self.m
        # _place of each point, written out (a call a point was a tenth of the online form's time)
        points = []
        for r, z in ((self.l3, self.l4), (r3, z3), (r4, z4), (r5, z4), (r5, z4 - self.l6)):
            x, y = r * c1, r * s1
            points.append((m0 * x + m1 * y + m2 * z + m3, m4 * x + m5 * y + m6 * z + m7, m8 * x + m9 * y + m10 * z + m11))
        shoulder, elbow, wrist, flange, tcp = points
        segs = [self.column, (shoulder, elbow), (elbow, wrist), (wrist, flange), (flange, tcp)]
        bounds = [self.column_bounds, _bounds6(shoulder, elbow), _bounds6(elbow, wrist), _bounds6(wrist, flange),
                  _bounds6(flange, tcp)]
        return segs, bounds


def _whole6(bounds: list, grow: float) -> tuple:
    """The bounds of a whole arm (its bodies' bounds), grown by ``grow`` (mm)."""
    lx, ly, lz, hx, hy, hz = bounds[0]
    for b in bounds[1:]:
        if b[0] < lx:
            lx = b[0]
        if b[1] < ly:
            ly = b[1]
        if b[2] < lz:
            lz = b[2]
        if b[3] > hx:
            hx = b[3]
        if b[4] > hy:
            hy = b[4]
        if b[5] > hz:
            hz = b[5]
    return lx - grow, ly - grow, lz - grow, hx + grow, hy + grow, hz + grow


class RowDistances:
    """:func:`station_distances` one row at a time, in plain floats: ``rd(row)`` is the list of
    the P distances (mm) of one joint row (8 values, deg), in the order of :attr:`Station.pairs`.

    The same bodies, broad phase (each body against the other whole arm, each body against an
    obstacle, the part's bounds) and closed forms, each value min(true distance, horizon): equal
    to the vectorised routine to round-off (tested to 1e-9 mm; the trigonometry is libm's here).
    """

    def __init__(self, station: Station):
        self.horizon = station.horizon_mm
        self.arms = (_ArmRow(station.arm_a), _ArmRow(station.arm_b))
        self.boxes = tuple((tuple(ob.min_mm.tolist()), tuple(ob.max_mm.tolist()),
                            tuple(ob.min_mm.tolist() + ob.max_mm.tolist())) for ob in station.obstacles)
        self.part = None if station.part is None else (station.part.width_mm / 2.0, station.part.height_mm / 2.0)
        # the part lies within this distance (mm) of the TCP-TCP segment (its half cross-section's diagonal)
        self.part_radius = 0.0 if self.part is None else math.hypot(*self.part)
        self.tcps = None  # both TCPs in ZA at the last row whose part was measured (mm)
        # the columns stand still: their distance to each obstacle is that of any row
        self._column_box = tuple(tuple(self._body_box(arm, 0, arm.column, arm.column_bounds, box, self.horizon)
                                       for box in self.boxes) for arm in self.arms)
        # what each pair of Station.pairs measures: "arm-arm", or arm "A"/"B" or "part" against box n
        self.kinds = (("arm-arm", None),) + tuple(
            (kind, n) for n in range(len(self.boxes)) for kind in (("A", "B", "part") if self.part else ("A", "B")))

    def __call__(self, row, skip: list[bool] | None = None) -> list[float | None]:
        """The distances of ``row``; with ``skip`` (P flags) the flagged pairs are not measured
        (None) and an arm whose pairs are all skipped is not placed."""
        arm_a, arm_b = self.arms
        need_a, need_b = (True, True) if skip is None else self._arms_needed(skip)
        seg_a, bounds_a = arm_a.bodies(row[0], row[1], row[2]) if need_a else (None, None)
        seg_b, bounds_b = arm_b.bodies(row[4], row[5], row[6]) if need_b else (None, None)
        part = None
        out = []
        for p, (kind, n) in enumerate(self.kinds):
            if skip is not None and skip[p]:
                out.append(None)
            elif kind == "arm-arm":
                out.append(self._arm_arm(seg_a, bounds_a, seg_b, bounds_b))
            elif kind == "part":
                self.tcps = seg_a[4][1], seg_b[4][1]
                part = part or self._part_frame(*self.tcps)
                out.append(self._part_box(part, self.boxes[n]))
            else:
                arm, segs, bounds = (arm_a, seg_a, bounds_a) if kind == "A" else (arm_b, seg_b, bounds_b)
                least = self._column_box[kind == "B"][n]
                for k in range(1, 5):
                    least = self._body_box(arm, k, segs[k], bounds[k], self.boxes[n], least)
                out.append(least)
        return out

    def _arms_needed(self, skip: list[bool]) -> tuple[bool, bool]:
        need_a = need_b = False
        for (kind, _), skipped in zip(self.kinds, skip):
            if not skipped:
                need_a = need_a or kind != "B"
                need_b = need_b or kind != "A"
        return need_a, need_b

    def _arm_arm(self, seg_a, bounds_a, seg_b, bounds_b) -> float:
        horizon = self.horizon
        arm_a, arm_b = self.arms
        # a body pair can come near only where each body comes near the other whole arm
        whole_a, whole_b = _whole6(bounds_a, arm_a.r_max), _whole6(bounds_b, arm_b.r_max)
        near_a = [k for k in range(5) if _gap_sq(bounds_a[k], whole_b) < (horizon + arm_a.radii[k]) ** 2]
        if not near_a:
            return horizon
        near_b = [k for k in range(5) if _gap_sq(bounds_b[k], whole_a) < (horizon + arm_b.radii[k]) ** 2]
        least = horizon
        for i in near_a:
            pa, ra = seg_a[i], arm_a.radii[i]
            for j in near_b:
                radii = ra + arm_b.radii[j]
                reach = least + radii  # bounds this far apart hold no nearer pair than the best so far
                if _gap_sq(bounds_a[i], bounds_b[j]) < reach * reach:
                    pb = seg_b[j]
                    least = min(least, segment_segment_scalar(pa[0], pa[1], pb[0], pb[1]) - radii)
        return least

    @staticmethod
    def _body_box(arm: _ArmRow, k: int, seg: tuple, bounds: tuple, box: tuple, least: float) -> float:
        """min(``least``, body k's distance to the box) (mm), the closed form only where the
        bounds come nearer than ``least`` plus the radius."""
        radius = arm.radii[k]
        reach = least + radius
        if not _gap_sq(bounds, box[2]) < reach * reach:
            return least
        (x0, y0, z0), (x1, y1, z1) = seg
        # the column and the flange are vertical: the cheap closed form, as the vectorised one
        exact = vertical_segment_box_scalar(x0, y0, z0, z1, box[0], box[1]) if (x0 == x1 and y0 == y1) \
            else segment_box_scalar(seg[0], seg[1], box[0], box[1])
        return min(least, exact - radius)

    def _part_frame(self, tcp_a: tuple, tcp_b: tuple) -> tuple:
        """The part box between the TCPs as :func:`_part_frame` builds it: centre, axes, half (mm)."""
        ux, uy, uz = tcp_b[0] - tcp_a[0], tcp_b[1] - tcp_a[1], tcp_b[2] - tcp_a[2]
        length = math.sqrt(ux * ux + uy * uy + uz * uz)
        scale = 1.0 / (length if length > 0.0 else 1.0)
        ux, uy, uz = ux * scale, uy * scale, uz * scale
        flat = math.sqrt(ux * ux + uy * uy)
        if flat < _VERTICAL_SINE:
            wx, wy = 0.0, 1.0
        else:
            inv = 1.0 / flat
            wx, wy = -uy * inv, ux * inv
        axes = ((ux, uy, uz), (wx, wy, 0.0), (-uz * wy, uz * wx, ux * wy - uy * wx))
        centre = (0.5 * (tcp_a[0] + tcp_b[0]), 0.5 * (tcp_a[1] + tcp_b[1]), 0.5 * (tcp_a[2] + tcp_b[2]))
        half = (length / 2.0, self.part[0], self.part[1])
        reach = [abs(axes[0][i]) * half[0] + abs(axes[1][i]) * half[1] + abs(axes[2][i]) * half[2] for i in range(3)]
        bounds = tuple(centre[i] - reach[i] for i in range(3)) + tuple(centre[i] + reach[i] for i in range(3))
        return centre, axes, half, bounds

    def _part_box(self, part: tuple, box: tuple) -> float:
        centre, axes, half, bounds = part
        horizon = self.horizon
        if not _gap_sq(bounds, box[2]) < horizon * horizon:
            return horizon
        if abs(axes[0][2]) < LEVEL_PART_SINE:
            exact = level_box_box_scalar(centre, axes[0][:2], half, box[0], box[1])
        else:
            exact = box_box_scalar(centre, axes, half, box[0], box[1])
        return min(exact, horizon)


def clearance_findings(station: Station, joints_deg: np.ndarray, sample_time: float) -> ClearanceResult:
    """Whole-program form: the distances of every row (N, 8) [deg] at period ``sample_time`` [s]."""
    distance = station_distances(station, joints_deg)
    under = distance < station.clearance_mm
    findings = []
    for p in np.flatnonzero(under.any(axis=0)):
        robot, against = station.pairs[p]
        findings.append(ClearanceFinding(robot, against, float(np.argmax(under[:, p]) * sample_time),
                                         float(distance[:, p].min()), station.clearance_mm))
    return ClearanceResult(station.pairs, distance, tuple(findings), station.horizon_mm)


class ClearanceStepper:
    """Online form: :meth:`push` one row per control cycle; the first breach is known at its cycle.

    Each push is one :class:`RowDistances` call (plain floats, no numpy). With ``keep_distances``
    every pair is measured at every row and kept for :meth:`finish` (a plot). Without it (a
    control loop, which may run for hours) only the findings are kept, and a pair is not measured
    while it provably keeps the clearance: its last measured distance, less the most its bodies
    can have moved since, stays at or above the clearance (how far they can have moved: each
    arm's odometer, :meth:`_odometers`). The findings (first times, peaks) are the same either way:
    a row skipped is never under the clearance, and the least distance of a pair that breaks it
    is under the clearance, so never at a skipped row.
    """

    def __init__(self, station: Station, sample_time: float, keep_distances: bool = True):
        self.station = station
        self.dt = sample_time
        self.k = -1
        self._distances = RowDistances(station)
        self._clearance = station.clearance_mm
        self._pairs = station.pairs
        self._rows = array("d") if keep_distances else None
        self._first: dict[int, float] = {}
        self._least = [math.inf] * len(self._pairs)
        self.last: list[float | None] = []  # the distances of the last row pushed, mm (None: not measured)
        self.new: tuple[tuple[str | None, str], ...] = ()  # pairs first under the clearance at the last push
        # the lean form's state: how far each arm's bodies can have moved since the first row (mm),
        # and per pair the odometer reading (A, B or their sum) up to which it keeps the clearance
        self._previous = None
        self._odometer_a = self._odometer_b = 0.0
        # which odometer bounds each pair's motion: both arms', A's, B's; the part's, both (its TCPs)
        self._movers = tuple({"arm-arm": 0, "A": 1, "B": 2, "part": 0}[kind] for kind, _ in self._distances.kinds)
        self._until = [-math.inf] * len(self._pairs)
        self._until_ab = self._until_a = self._until_b = -math.inf  # the least of them per odometer
        self._unmeasured = [None] * len(self._pairs)

    def push(self, row) -> bool:
        """Check the next row (8 joint values, deg); True when every pair keeps the clearance at it."""
        self.k += 1
        if self._rows is not None:
            distance = self.last = self._distances(row)
            self._rows.extend(distance)
        else:
            a, b = self._odometers(row)
            if a < self._until_a and b < self._until_b and a + b < self._until_ab:
                self.last, self.new = self._unmeasured, ()  # the common case of a loop: nothing near
                return True
            distance = self.last = self._measure_due(row, a, b)
        least, clearance = self._least, self._clearance
        ok = True
        for p, d in enumerate(distance):
            if d is None:
                continue
            if d < least[p]:
                least[p] = d
            if d < clearance:
                ok = False
        self.new = () if ok else self._note_breaches(distance)
        return ok

    def _odometers(self, row) -> tuple[float, float]:
        """Each arm's odometer moved on to ``row``: plus the most any point of its bodies can have
        moved since the last row (mm), the chain's lengths times each joint's turn, JT1..JT3 (a
        capsule's distance to anything changes by no more than its segment's points move)."""
        previous, self._previous = self._previous, tuple(row)
        if previous is not None:
            arm_a, arm_b = self._distances.arms
            self._odometer_a += _motion_mm(arm_a.mm_per_rad, row[0] - previous[0], row[1] - previous[1],
                                           row[2] - previous[2])
            self._odometer_b += _motion_mm(arm_b.mm_per_rad, row[4] - previous[4], row[5] - previous[5],
                                           row[6] - previous[6])
        return self._odometer_a, self._odometer_b

    def _measure_due(self, row, a: float, b: float) -> list[float | None]:
        """Measure the pairs whose odometer reached its bound, and set their new bounds."""
        readings = (a + b, a, b)
        until, movers, kinds = self._until, self._movers, self._distances.kinds
        skip = [readings[m] < until[p] for p, m in enumerate(movers)]
        distance = self._distances(row, skip)
        margin = self._clearance + CLEARANCE_BOUND_SLACK_MM
        least = [math.inf, math.inf, math.inf]
        for p, d in enumerate(distance):
            if d is not None:
                if kinds[p][0] == "part":
                    d = self._part_bound(kinds[p][1], d)
                until[p] = readings[movers[p]] + (d - margin)  # distance less motion stays >= clearance
            if until[p] < least[movers[p]]:
                least[movers[p]] = until[p]
        self._until_ab, self._until_a, self._until_b = least
        return distance

    def _part_bound(self, box: int, distance: float) -> float:
        """A lower bound (mm) of the part's distance to a box that moves with the TCPs: the part
        lies within ``part_radius`` of the TCP-TCP segment, whose points move no more than the
        TCPs (bodies' points, on both odometers). Only worth its segment-box distance when the
        part is beyond the horizon; nearer, -inf: measured again at the next row."""
        rd = self._distances
        if distance < rd.horizon:
            return -math.inf
        lo, hi, _ = rd.boxes[box]
        return segment_box_scalar(*rd.tcps, lo, hi) - rd.part_radius

    def _note_breaches(self, distance: list[float]) -> tuple:
        new = []
        for p, d in enumerate(distance):
            if d is not None and d < self._clearance and p not in self._first:
                self._first[p] = self.k * self.dt
                new.append(self._pairs[p])
        return tuple(new)

    def new_findings(self) -> tuple[ClearanceFinding, ...]:
        """The pairs first under the clearance at the last push, as findings at its time; the
        peak is the distance at that row (the least so far)."""
        index = {pair: p for p, pair in enumerate(self._pairs)}
        return tuple(ClearanceFinding(*pair, self.k * self.dt, self.last[index[pair]], self._clearance)
                     for pair in self.new)

    def finish(self) -> ClearanceResult:
        """The findings, and the distances of every row pushed so far ((0, P) without ``keep_distances``)."""
        pairs = self._pairs
        findings = tuple(ClearanceFinding(*pairs[p], self._first[p], float(self._least[p]), self._clearance)
                         for p in sorted(self._first))
        rows = self._rows if self._rows is not None else array("d")
        distance = np.frombuffer(rows, dtype=np.float64).reshape(-1, len(pairs)).copy()
        return ClearanceResult(pairs, distance, findings, self.station.horizon_mm)


def clearance_violations(station: Station, joints_deg: np.ndarray, sample_time: float) -> list[Violation]:
    """Every pair of bodies closer than the station's clearance at some row of joints (N, 8)
    [deg]: kind "clearance", robot "A"/"B" (None: the part), ``against`` the other body, peak the
    least distance (mm), limit the clearance (mm).

    The findings of :func:`clearance_findings` (first row under the clearance, least distance per
    pair), with the odometer skip of :class:`ClearanceStepper` in vectorised form: distances are
    measured at every ``_SKIP_ROWS``-th row (and the last), and the rows between two of them
    only where a lower bound of some pair's distance there, from the two measured ends less how
    far the pair's bodies can have moved (:func:`_motion_mm`), falls under the clearance. A row
    not measured is provably not under the clearance, so the first times and least distances of
    the pairs that break it come from measured rows, of the same value as in the whole pass.
    """
    q = np.asarray(joints_deg, dtype=np.float64)
    n = q.shape[0]
    first: dict[int, int] = {}
    least = np.full(len(station.pairs), np.inf)
    chunk = _SKIP_ROWS * _SKIP_INTERVALS
    # chunks of rows that share their edge row, so no interval straddles two of them (the
    # temporaries stay a few MB whatever the run)
    for start in range(0, max(n - 1, 1), chunk):
        rows, distance = _measured_rows(station, q[start:start + chunk + 1])
        np.minimum(least, distance.min(axis=0, initial=np.inf), out=least)
        under = distance < station.clearance_mm
        for p in np.flatnonzero(under.any(axis=0)):
            first.setdefault(int(p), start + int(rows[np.argmax(under[:, p])]))
    findings = (ClearanceFinding(*station.pairs[p], first[p] * sample_time, float(least[p]), station.clearance_mm)
                for p in sorted(first))
    return [f.violation() for f in findings]


def _measured_rows(station: Station, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows of joints ``q`` (M, 8) [deg] that must be measured, ascending, and their distances
    (R, P) in mm as :func:`station_distances` gives them; every row left out is provably at or
    over the clearance for every pair (plus ``CLEARANCE_BOUND_SLACK_MM``)."""
    m = q.shape[0]
    coarse = np.arange(0, m, _SKIP_ROWS)
    if m > 0 and coarse[-1] != m - 1:
        coarse = np.append(coarse, m - 1)
    at_coarse = station_distances(station, q[coarse])
    if coarse.size < 2:
        return coarse, at_coarse
    # per-interval motion bounds (mm) of each arm: sums of the per-row bound over the interval's
    # own steps (reduceat, not differences of one running sum, whose round-off grows with the run)
    step = np.diff(q, axis=0)
    starts = coarse[:-1]
    moved_a = np.add.reduceat(_motion_mm(_mm_per_rad(station.arm_a.links), step[:, 0], step[:, 1], step[:, 2]),
                              starts)
    moved_b = np.add.reduceat(_motion_mm(_mm_per_rad(station.arm_b.links), step[:, 4], step[:, 5], step[:, 6]),
                              starts)
    # A lower bound at the coarse rows of each pair's distance that moves no faster than its
    # bodies. A distance clipped at the horizon is one: min(true, horizon) <= true, and the clip
    # is 1-Lipschitz, so it changes no faster than the truth. The part is not (the box turns
    # and stretches with the TCP-TCP segment): its bound is that segment's distance less the
    # part's radius about it, as the stepper's _part_bound.
    bound = at_coarse.copy()
    moved = np.empty((coarse.size - 1, len(station.pairs)))
    for p, (robot, against) in enumerate(station.pairs):
        # an arm against an obstacle moves with that arm; arm-arm and the part with both
        alone = against.startswith("obstacle:") and robot is not None
        moved[:, p] = (moved_a if robot == "A" else moved_b) if alone else moved_a + moved_b
    if station.part is not None and station.obstacles:
        tcp_a = arm_segments_by_coordinate(station.arm_a.links, q[coarse, :4], station.arm_a.base2za)[-1, 1].T
        tcp_b = arm_segments_by_coordinate(station.arm_b.links, q[coarse, 4:], station.arm_b.base2za)[-1, 1].T
        part_radius = math.hypot(station.part.width_mm / 2.0, station.part.height_mm / 2.0)
        obstacles = iter(station.obstacles)
        for p, (robot, _) in enumerate(station.pairs):
            if robot is None:
                ob = next(obstacles)
                bound[:, p] = segment_box(tcp_a, tcp_b, ob.min_mm, ob.max_mm) - part_radius
    # at a row between coarse rows i and i+1 the pair is at least max(b_i - x, b_i+1 - (M - x)),
    # x how far it moved from row i, M over the interval: never under the mean of the two
    lower = 0.5 * (bound[:-1] + bound[1:] - moved)
    near = (lower < station.clearance_mm + CLEARANCE_BOUND_SLACK_MM).any(axis=1)
    if not near.any():
        return coarse, at_coarse
    inside = np.repeat(near, np.diff(coarse))  # per row 0..m-2: in an interval that may come near
    inside[coarse[:-1]] = False  # measured already
    between = np.flatnonzero(inside)
    rows = np.concatenate([coarse, between])
    distance = np.concatenate([at_coarse] + [station_distances(station, q[between[i:i + _ROWS_BLOCK]])
                                             for i in range(0, between.size, _ROWS_BLOCK)])
    order = np.argsort(rows, kind="stable")
    return rows[order], distance[order]
