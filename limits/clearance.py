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

Two forms, one rule: :func:`clearance_findings` for a whole program, :class:`ClearanceStepper`
one row per control cycle; both call :func:`station_distances`, whose numbers depend only on
the row (no reduction across rows), so they agree bit for bit on the same rows (tested).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from limits.checks import Violation
from limits.distances import box_box, level_box_box, segment_box, segment_segment, vertical_segment_box
from limits.geometry import ArmGeometry, arm_segments_by_coordinate
from limits.models import Links
from limits.tolerances import CLEARANCE_EXACT_BAND_MM, LEVEL_PART_SINE

#: Body pairs per block of the closed forms: their (8, block) temporaries stay in the CPU cache.
_BLOCK = 4096
#: Rows per block of :func:`clearance_violations` (its temporaries stay a few MB whatever the run).
_ROWS_BLOCK = 4096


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
    vertical = flat < 1e-9  # a segment straight up: any horizontal direction is across it
    inv = 1.0 / np.where(vertical, 1.0, flat)
    wx, wy = np.where(vertical, 0.0, -uy * inv), np.where(vertical, 1.0, ux * inv)
    axes = np.empty((len(length), 3, 3))
    axes[:, 0, 0], axes[:, 0, 1], axes[:, 0, 2] = ux, uy, uz
    axes[:, 1, 0], axes[:, 1, 1], axes[:, 1, 2] = wx, wy, 0.0
    axes[:, 2, 0], axes[:, 2, 1], axes[:, 2, 2] = -uz * wy, uz * wx, ux * wy - uy * wx  # u x across
    half = np.empty((len(length), 3))
    half[:, 0], half[:, 1], half[:, 2] = length / 2.0, part.width_mm / 2.0, part.height_mm / 2.0
    return _PartFrame(0.5 * (tcp_a + tcp_b), axes, half)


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
    """Online form: :meth:`push` one row per control cycle; the first breach is known at its cycle."""

    def __init__(self, station: Station, sample_time: float):
        self.station = station
        self.dt = sample_time
        self.k = -1
        self.rows: list[np.ndarray] = []
        self._first: dict[int, float] = {}
        self._least = np.full(len(station.pairs), np.inf)
        self.new: list[tuple[str | None, str]] = []  # pairs first under the clearance at the last push

    def push(self, row) -> bool:
        """Check the next row (8 joint values, deg); True when every pair keeps the clearance at it."""
        self.k += 1
        distance = station_distances(self.station, np.asarray(row, dtype=np.float64).reshape(1, 8))[0]
        self.rows.append(distance)
        np.minimum(self._least, distance, out=self._least)
        under = np.flatnonzero(distance < self.station.clearance_mm)
        self.new = [self.station.pairs[p] for p in under if p not in self._first]
        for p in under:
            self._first.setdefault(int(p), self.k * self.dt)
        return under.size == 0

    def finish(self) -> ClearanceResult:
        """The findings and distances of every row pushed so far."""
        pairs = self.station.pairs
        findings = tuple(ClearanceFinding(*pairs[p], self._first[p], float(self._least[p]), self.station.clearance_mm)
                         for p in sorted(self._first))
        distance = np.array(self.rows).reshape(-1, len(pairs))
        return ClearanceResult(pairs, distance, findings, self.station.horizon_mm)


def clearance_violations(station: Station, joints_deg: np.ndarray, sample_time: float) -> list[Violation]:
    """Every pair of bodies closer than the station's clearance at some row of joints (N, 8)
    [deg]: kind "clearance", robot "A"/"B" (None: the part), ``against`` the other body, peak the
    least distance (mm), limit the clearance (mm)."""
    # In blocks of rows, the findings of clearance_findings (first row under the clearance, least
    # distance per pair): the segments, bounds and masks of a whole program would be about a
    # kilobyte a row at once.
    q = np.asarray(joints_deg, dtype=np.float64)
    first: dict[int, int] = {}
    least = np.full(len(station.pairs), np.inf)
    for start in range(0, max(q.shape[0], 1), _ROWS_BLOCK):
        distance = station_distances(station, q[start:start + _ROWS_BLOCK])
        np.minimum(least, distance.min(axis=0, initial=np.inf), out=least)
        under = distance < station.clearance_mm
        for p in np.flatnonzero(under.any(axis=0)):
            first.setdefault(int(p), start + int(np.argmax(under[:, p])))
    return [Violation(station.pairs[p][0], None, "clearance", first[p] * sample_time, float(least[p]),
                      station.clearance_mm, against=station.pairs[p][1]) for p in sorted(first)]
