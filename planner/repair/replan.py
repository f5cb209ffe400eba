"""Path repair: bend the pair's task path as little as possible to stay in range (and clear).

The casadi/ipopt adapter of the repair stage (:mod:`planner.repair.run`, step 3). It takes a task
path (both TCPs in task frame ZA, both gammas) whose IK leaves a joint's range (or the reach)
somewhere in the middle, and returns a nearby path that stays inside at every sample, with the
start and goal samples unchanged and the carried object's length exact.

Formulation (all angles in rad inside, mm and deg at the edges)::

    object midpoint   m(s)   = m0(s) + sum_k phi_k(s) dm_k            (dm_k: 3 per knot, mm)
    object heading    psi(s) = psi0(s) + sum_k phi_k(s) dpsi_k        (dpsi_k: 1 per knot)
    object pitch      theta(s) = theta0(s)                            (not changed)
    u = (cos theta cos psi, cos theta sin psi, sin theta)
    A = m - l0/2 u,   B = m + l0/2 u,   gamma_X = gamma_X,in + (psi - psi0)

``m0, psi0, theta0`` are the input path's midpoint, heading and pitch; ``l0`` is |B - A| at the
start sample, so |B - A| = l0 holds at every sample by construction, not by a constraint. The
``phi_k`` are the natural cubic spline basis through ``knots`` knots placed on samples; the
corrections at the first and last knot are not variables (zero), so start and goal stay put and
the correction is C2-smooth. The orientation is the generator's: it follows the line between the
TCPs (cell-format spec, "The generator"), so a heading correction turns both gammas with it.

Constraints at every interior knot and halfway between knots, for both robots: each joint within
``[min + margin, max - margin]`` and the wrist distance within
``[|l1 - l2| + REACH_MARGIN_MM, l1 + l2 - REACH_MARGIN_MM]``. The joints there are the closed-form
IK of :mod:`limits.kinematics` (eqs. 5-10) written symbolically in casadi: JT1 as an angle
*relative to the input path's* (unwrapped) JT1, so it has no branch cut along the path; the
law-of-cosines argument of ``acos`` clamped so that iterates outside the reach give finite
values. After each solve the full-resolution path is checked with the numpy IK; samples between
knots that leak out of the margin band become constraint points themselves and the problem is
solved again (at most ``MAX_RETRIES`` times).

Objective: the mean over all N samples of |A - A_in|^2 + |B - B_in|^2, which is exactly
``2 |dm|^2 + 2 l0 l_in cos^2(theta0) sin^2(dpsi / 2)`` plus a constant; the heading part is
taken to second order (``sin^2(x / 2) ~ x^2 / 4``), so the objective is a fixed quadratic form in
the knot corrections (Gram matrices of the basis over all samples), plus a small penalty on the
corrections' second differences across knots.

Clearance (:func:`replan_clearance`, the repair's ``clearance`` method): the same problem, and at
the constraint points where a pair of the station's bodies comes within its horizon (clearance +
CLEARANCE_EXACT_BAND_MM), a separating plane per body pair (:mod:`planner.repair.clearance`: each
moving arm body and the part against each obstacle, every body of A against every body of B),
aiming at the clearance plus REPLAN_CLEARANCE_MARGIN_MM. After each solve the full-resolution path
is measured with the closed forms of :mod:`limits.clearance`; the worst sample of each run under
the target becomes a constraint point. A pair under the clearance at the start or goal makes
the problem infeasible before any solve (a wall across an arm's whole reach between its start
and goal is one: the arm joins its fixed base to its TCP, so at one end it crosses the wall).

A joint's margin is at most a quarter of its range, and it is reduced, side by side, to what the start and goal leave: a start 0.3 deg
from JT2's lower limit makes JT2's lower margin 0.3 deg, so the ends themselves never conflict
with the constraints. A start or goal outside the range, out of reach or singular makes the
problem infeasible before any solve.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from coordmotion.limits.clearance import station_distances
from coordmotion.limits.kinematics import IKStatus
from coordmotion.limits.tolerances import REPLAN_BAND_SLACK_DEG as BAND_SLACK_DEG
from coordmotion.limits.tolerances import REPLAN_REACH_MARGIN_MM as REACH_MARGIN_MM
from coordmotion.limits.tolerances import SINGULAR_RADIUS_MM
from coordmotion.planner.cell import Cell
from coordmotion.planner.pair import joints_of_path
from coordmotion.planner.repair import clearance as sep
from coordmotion.planner.repair.branches import TURN_COLUMNS, apply_turns, pair_turns
from coordmotion.planner.types import Status

#: TCPs kept this far from their robot's JT1 axis (mm): well above SINGULAR_RADIUS_MM so that
#: JT1 (an atan2 of the TCP) stays smooth for the solver.
MIN_RADIUS_MM = 20.0 * SINGULAR_RADIUS_MM
#: Weight of the knots' second differences against the mean squared deviation (1): small, it
#: only picks the smoothest of nearly equal corrections.
SMOOTHNESS_WEIGHT = 1e-2
#: A joint's margin takes at most this share of its range on each side (1): a narrow window
#: keeps room in its middle.
MAX_MARGIN_SHARE = 0.25
#: Re-solves with the leaking samples as extra constraint points, after the first solve.
MAX_RETRIES = 3
#: Keeps acos's argument this far inside [-1, 1] while iterates are out of reach (1): its
#: derivative stays finite; feasible points are far from it (REACH_MARGIN_MM).
ACOS_CLAMP = 1e-9
#: Ipopt's iteration cap per solve.
MAX_ITERATIONS = 300

ROBOTS = ("A", "B")


@dataclass(frozen=True)
class Replanned:
    """A re-planned task path (or why there is none).

    ``status`` is "ok" (every joint inside its range at every sample, and for
    :func:`replan_clearance` every pair of the station's bodies at least the clearance apart),
    "infeasible" (no such path exists within this formulation: a start or goal outside or too
    close, or the NLP proven locally
    infeasible by ipopt) or "failed" (the solver stopped without an answer, or samples still
    leak out after the retries). The arrays are the full-resolution path: the input path where
    the status is not "ok". Shapes: ``a_in_za`` (N, 3) mm, ``b_in_za`` (N, 3) mm, ``gamma``
    (N, 2) deg (A in ZA, B in ZB).
    """

    status: Status
    a_in_za: np.ndarray
    b_in_za: np.ndarray
    gamma: np.ndarray
    message: str
    max_deviation_mm: float = 0.0  # max over samples and both TCPs of |new - input|
    iterations: int = 0  # ipopt iterations, summed over the solves
    solves: int = 0  # ipopt solves (1 + retries), 0 where none was needed or possible


@dataclass(frozen=True)
class _Band:
    """Per robot: joint bounds (4,) deg and wrist-distance bounds (mm) the constraints use."""

    low: np.ndarray
    high: np.ndarray
    reach_low: float
    reach_high: float


def replan_ranges(cell: Cell, a_in_za, b_in_za, gamma, *, margin_deg: float = 1.0, knots: int = 40) -> Replanned:
    """Bend the task path so every joint of both robots stays ``margin_deg`` inside its range.

    ``a_in_za`` (N, 3) and ``b_in_za`` (N, 3): the TCPs in task frame ZA, mm; ``gamma`` (N, 2):
    the TCP gammas in deg, A in ZA and B in ZB. ``margin_deg`` (deg) is kept at the constraint
    points; ``knots`` (>= 3) spline knots carry the correction, the first and last fixed at 0.
    Returns a :class:`Replanned`; infeasibility is its status, never an exception. Bad
    arguments raise ``ValueError``.
    """
    return _replan(cell, a_in_za, b_in_za, gamma, margin_deg, knots, None)


def replan_clearance(cell: Cell, a_in_za, b_in_za, gamma, *, margin_deg: float = 1.0,
                     knots: int = 40) -> Replanned:
    """:func:`replan_ranges` that also keeps the station's clearance (``cell.station``) at every
    sample: each moving arm body and the part from each obstacle, and arm A from arm B, by
    separating planes (:mod:`planner.repair.clearance`), aiming at the clearance plus
    REPLAN_CLEARANCE_MARGIN_MM. "ok" only where the full-resolution path keeps the clearance at
    every sample (closed forms of :mod:`limits.clearance`) and every joint in its range.
    """
    return _replan(cell, a_in_za, b_in_za, gamma, margin_deg, knots, cell.station)


def _replan(cell: Cell, a_in_za, b_in_za, gamma, margin_deg: float, knots: int, station) -> Replanned:
    a_in, b_in, g_in = _check_arrays(a_in_za, b_in_za, gamma)
    if not (math.isfinite(margin_deg) and margin_deg >= 0.0):
        raise ValueError(f"margin_deg must be a finite number >= 0 deg, got {margin_deg!r}")
    if int(knots) != knots or knots < 3:
        raise ValueError(f"knots must be an integer >= 3, got {knots!r}")
    started = time.perf_counter()
    geo = _Geometry(a_in, b_in, g_in)
    ref_joints, ref_status = joints_of_path(cell, a_in, b_in, g_in)
    turns = pair_turns(ref_joints, *_position_bounds(cell))
    ref_joints = apply_turns(ref_joints, turns)

    where, problem = _endpoint_problem(cell, ref_joints, ref_status)
    if problem:
        return _unchanged(a_in, b_in, g_in, Status.INFEASIBLE,
                          f"at the {where} itself, not between: {problem}; no path can start or end there")
    targets = None
    if station is not None:
        ends = station_distances(station, ref_joints[[0, -1]])
        where, problem = sep.end_problem(station, ends)
        if problem:
            return _unchanged(a_in, b_in, g_in, Status.INFEASIBLE,
                              f"at the {where} itself, not between: {problem}; no path can start or end there")
        targets = sep.targets_mm(station, ends)
    bands = {name: _band(cell, name, ref_joints[[0, -1], 4 * i: 4 * i + 4], margin_deg) for i, name in enumerate(ROBOTS)}

    n = a_in.shape[0]
    if n < 3:  # a motion of one or two samples (goals at the starts): start and goal are kept
        return _unchanged(a_in, b_in, g_in, Status.INFEASIBLE,
                          f"the path is its start and goal only ({n} sample{'s' if n > 1 else ''}): "
                          "a re-plan keeps both, so there is nothing between them to move")
    knot_index = np.unique(np.round(np.linspace(0, n - 1, min(int(knots), n))).astype(int))
    if knot_index.size < 3:
        return _unchanged(a_in, b_in, g_in, Status.FAILED, f"a path of {n} samples leaves no interior knot")
    basis = _spline_basis(knot_index.astype(float), np.arange(n, dtype=float))[:, 1:-1]
    basis[[0, -1]] = 0.0  # exactly zero at the ends, not only to round-off

    zero = np.zeros((basis.shape[1], 4))
    path = _Candidate.of(cell, geo.path(basis, zero), turns, bands, station, targets)
    if path.fine:  # already inside and clear: only the object's length is made exact
        return _ok(a_in, b_in, path, cell, started, 0, 0, "no correction needed", station)

    # Constraint points: every interior knot and the sample halfway between each pair of knots,
    # where a spline's bulge between knots is largest; leaks elsewhere are added on retry.
    halfway = (knot_index[:-1] + knot_index[1:]) // 2
    points = sorted(set(knot_index[1:-1].tolist()) | set(halfway[(halfway > 0) & (halfway < n - 1)].tolist()))
    weights = _objective(geo, basis)
    corrections = zero
    iterations = 0
    # clearance is stated only where a pair comes within the horizon (and where it was lacking)
    near = [] if station is None else [k for k in points if path.distances[k].min() < station.horizon_mm]
    for attempt in range(MAX_RETRIES + 1):
        near = sorted(set(near) | {g.index for g in path.gaps})
        points = sorted(set(points) | set(near))
        planes = [] if station is None else sep.separations(station, near, path.joints, path.a, path.b, path.distances)
        outcome, corrections, its = _solve(cell, geo, basis, weights, points, ref_joints, bands, corrections,
                                           station, planes, targets)
        iterations += its
        if outcome != "Solve_Succeeded" and outcome != "Solved_To_Acceptable_Level":
            status = Status.INFEASIBLE if outcome == "Infeasible_Problem_Detected" else Status.FAILED
            return _unchanged(a_in, b_in, g_in, status,
                              f"ipopt: {outcome} after {iterations} iterations in {attempt + 1} solve(s) "
                              f"with {len(points)} constraint points and {len(planes)} separating planes; "
                              f"the last path checked had {path.describe(station)}",
                              iterations, attempt + 1)
        path = _Candidate.of(cell, geo.path(basis, corrections), turns, bands, station, targets)
        if path.fine:
            return _ok(a_in, b_in, path, cell, started, iterations, attempt + 1,
                       f"{len(points)} constraint points" + (f", {len(planes)} separating planes" if planes else ""),
                       station)
        points += [leak.index for leak in path.leaks]
    if path.fine_hard:
        return _ok(a_in, b_in, path, cell, started, iterations, MAX_RETRIES + 1,
                   f"inside the ranges and the clearance but not the full margin ({path.describe(station)})", station)
    return _unchanged(a_in, b_in, g_in, Status.FAILED,
                      f"samples between knots still break the constraints after {MAX_RETRIES + 1} solves "
                      f"({iterations} ipopt iterations): {path.describe(station)}; try more knots",
                      iterations, MAX_RETRIES + 1)


@dataclass(frozen=True)
class _Candidate:
    """A corrected path at full resolution and what it still lacks: its joint leaks against the
    margin band and, with a station, its pair distances (N, P) mm and the gaps under the targets."""

    a: np.ndarray
    b: np.ndarray
    gamma: np.ndarray
    joints: np.ndarray
    leaks: list
    hard_leaks: list
    distances: np.ndarray | None
    gaps: list
    hard_gaps: list

    @classmethod
    def of(cls, cell, path, turns, bands, station, targets) -> "_Candidate":
        a, b, g = path
        joints, status = joints_of_path(cell, a, b, g)
        joints = apply_turns(joints, turns)
        distances, gaps, hard = None, [], []
        if station is not None:
            distances = station_distances(station, joints)
            gaps = sep.gaps(station, distances, 0.5 * (targets + station.clearance_mm))
            hard = sep.gaps(station, distances, np.full(targets.shape, station.clearance_mm))
        return cls(a, b, g, joints, _leaks(cell, joints, status, bands), _leaks(cell, joints, status, bands, hard=True),
                   distances, gaps, hard)

    @property
    def fine(self) -> bool:
        return not self.leaks and not self.gaps

    @property
    def fine_hard(self) -> bool:
        return not self.hard_leaks and not self.hard_gaps

    def describe(self, station) -> str:
        text = _describe_leaks(self.leaks, self.a, self.b)
        if station is not None:
            text += "; " + sep.describe_gaps(station, self.gaps, self.a, self.b)
        return text


def _check_arrays(a_in_za, b_in_za, gamma) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    a = np.asarray(a_in_za, dtype=np.float64)
    b = np.asarray(b_in_za, dtype=np.float64)
    g = np.asarray(gamma, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] < 1:
        raise ValueError(f"a_in_za must have shape (N, 3) with N >= 1, got {a.shape}")
    if b.shape != a.shape:
        raise ValueError(f"b_in_za must have the shape of a_in_za {a.shape}, got {b.shape}")
    if g.shape != (a.shape[0], 2):
        raise ValueError(f"gamma must have shape ({a.shape[0]}, 2), got {g.shape}")
    for name, arr in (("a_in_za", a), ("b_in_za", b), ("gamma", g)):
        if not np.isfinite(arr).all():
            raise ValueError(f"{name} has non-finite values (first at row {int(np.argmax(~np.isfinite(arr).all(axis=1)))})")
    return a, b, g


class _Geometry:
    """The input path as the object's midpoint, heading and pitch; builds corrected paths."""

    def __init__(self, a: np.ndarray, b: np.ndarray, gamma: np.ndarray):
        v = b - a
        self.a, self.b, self.gamma = a, b, gamma
        self.mid = 0.5 * (a + b)
        self.length = np.linalg.norm(v, axis=1)
        self.l0 = float(self.length[0])
        if not self.l0 > 0.0:
            raise ValueError("the two TCPs coincide at the start sample: the object's line is undefined")
        self.heading = np.unwrap(np.arctan2(v[:, 1], v[:, 0]))
        self.pitch = np.arctan2(v[:, 2], np.hypot(v[:, 0], v[:, 1]))

    def path(self, basis: np.ndarray, corr: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A, B (N, 3) mm and gamma (N, 2) deg for knot corrections ``corr`` (K, 4): dm mm, dpsi rad."""
        delta = basis @ corr
        mid = self.mid + delta[:, :3]
        psi = self.heading + delta[:, 3]
        u = np.column_stack([np.cos(self.pitch) * np.cos(psi), np.cos(self.pitch) * np.sin(psi), np.sin(self.pitch)])
        half = 0.5 * self.l0 * u
        return mid - half, mid + half, self.gamma + np.degrees(delta[:, 3])[:, None]


def _spline_basis(knots: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Natural cubic spline interpolation as a matrix (len(x), len(knots)): values at x of knot values."""
    k = knots.size
    h = np.diff(knots)
    # Second derivatives M = S y with M_0 = M_{k-1} = 0 (natural end conditions).
    lhs = np.zeros((k, k))
    rhs = np.zeros((k, k))
    lhs[0, 0] = lhs[-1, -1] = 1.0
    for i in range(1, k - 1):
        lhs[i, i - 1], lhs[i, i], lhs[i, i + 1] = h[i - 1], 2.0 * (h[i - 1] + h[i]), h[i]
        rhs[i, i - 1] += 6.0 / h[i - 1]
        rhs[i, i] -= 6.0 / h[i - 1] + 6.0 / h[i]
        rhs[i, i + 1] += 6.0 / h[i]
    second = np.linalg.solve(lhs, rhs)
    j = np.clip(np.searchsorted(knots, x, side="right") - 1, 0, k - 2)
    t = (x - knots[j]) / h[j]
    out = np.zeros((x.size, k))
    rows = np.arange(x.size)
    out[rows, j] += 1.0 - t
    out[rows, j + 1] += t
    hh = (h[j] ** 2 / 6.0)[:, None]
    out += hh * (((1.0 - t) ** 3 - (1.0 - t))[:, None] * second[j] + (t**3 - t)[:, None] * second[j + 1])
    return out


def _endpoint_problem(cell: Cell, joints: np.ndarray, status: np.ndarray) -> tuple[str, str]:
    """("start" or "goal", why that sample itself is outside); ("", "") where both are fine."""
    for row, where in ((0, "start"), (-1, "goal")):
        for i, name in enumerate(ROBOTS):
            if status[row, i] != IKStatus.OK:
                return where, f"robot {name}'s {where} pose is {IKStatus(status[row, i]).name.lower().replace('_', ' ')}"
            lim = cell.robots[name].limits
            for j in range(4):
                q = joints[row, 4 * i + j]
                if not lim.position_min[j] <= q <= lim.position_max[j]:
                    text = (f"robot {name} JT{j + 1} is {q:.3f} deg at the {where}, outside its range "
                            f"{lim.position_min[j]:g}..{lim.position_max[j]:g} deg")
                    other = [q + 360.0 * k for k in (-2, -1, 1, 2)
                             if lim.position_min[j] <= q + 360.0 * k <= lim.position_max[j]]
                    if 4 * i + j in TURN_COLUMNS and other:  # the pose itself is fine on another branch
                        text += (f" on the branch the path arrives on; the same pose is {other[0]:.3f} deg, "
                                 f"but the path sweeps JT{j + 1} across its end stop to get there "
                                 f"(joints {joints[0, 4 * i + j]:.3f} -> {q:.3f} deg): approach the goal "
                                 f"the other way round the base")
                    return where, text
    return "", ""


def _band(cell: Cell, name: str, end_joints: np.ndarray, margin: float) -> _Band:
    """The constraint band of one robot: the margin, reduced side by side to what the ends leave.

    Each joint's margin is at most MAX_MARGIN_SHARE of its range; a start or goal nearer a limit
    than that reduces it on that side to the start's or goal's own distance from the limit.
    """
    r = cell.robots[name]
    lo, hi = r.limits.position_min, r.limits.position_max
    margin = np.minimum(margin, MAX_MARGIN_SHARE * (hi - lo))
    low_margin = np.minimum(margin, (end_joints - lo).min(axis=0))
    high_margin = np.minimum(margin, (hi - end_joints).min(axis=0))
    links = r.model.links
    return _Band(lo + low_margin, hi - high_margin,
                 abs(links.l1 - links.l2) + REACH_MARGIN_MM, links.l1 + links.l2 - REACH_MARGIN_MM)


@dataclass(frozen=True)
class _Leak:
    robot: str
    joint: int | None  # 1..4, None for reach
    index: int  # worst sample
    value: float
    bound: float


def _leaks(cell, joints, status, bands, hard: bool = False) -> list[_Leak]:
    """The worst sample of each joint (and the reach) of each robot that leaves its band, for
    joints (N, 8) on the ranges' branch and IK statuses (N, 2).

    ``hard``: against the joint ranges themselves (and IK status), not the margin band.
    """
    out = []
    for i, name in enumerate(ROBOTS):
        lim = cell.robots[name].limits
        band = bands[name]
        lo = lim.position_min if hard else band.low
        hi = lim.position_max if hard else band.high
        slack = 0.0 if hard else BAND_SLACK_DEG
        q = joints[:, 4 * i: 4 * i + 4]
        excess = np.maximum(lo - q, q - hi)
        for j in range(4):
            k = int(np.argmax(excess[:, j]))
            if excess[k, j] > slack:
                bound = lo[j] if q[k, j] < lo[j] else hi[j]
                out.append(_Leak(name, j + 1, k, float(q[k, j]), float(bound)))
        bad = np.flatnonzero(status[:, i] != IKStatus.OK)
        if bad.size:
            out.append(_Leak(name, None, int(bad[0]), float(status[bad[0], i]), 0.0))
    return out


def _describe_leaks(leaks: list[_Leak], a_in_za: np.ndarray, b_in_za: np.ndarray) -> str:
    """Where each leak is: its sample, how far along the path, and that robot's TCP in ZA (mm),
    so a cell engineer can find the spot (the path may be densified: samples are not times)."""
    parts = []
    n = a_in_za.shape[0]
    for leak in leaks:
        tcp = (a_in_za if leak.robot == "A" else b_in_za)[leak.index]
        where = (f"at sample {leak.index} of {n} ({100.0 * leak.index / max(n - 1, 1):.0f}% along the path, "
                 f"TCP {leak.robot} at ({tcp[0]:.1f}, {tcp[1]:.1f}, {tcp[2]:.1f}) mm in ZA)")
        if leak.joint is None:
            parts.append(f"robot {leak.robot} out of reach {where}")
        else:
            parts.append(f"robot {leak.robot} JT{leak.joint} {leak.value:.3f} deg {where} "
                         f"(bound {leak.bound:.3f} deg)")
    return ", ".join(parts) if parts else "no joint outside"


def _objective(geo: _Geometry, basis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The quadratic objective's matrices (K, K) for the midpoint and the heading corrections.

    Mean squared deviation over all N samples (see the module docstring) as Gram matrices of the
    basis, plus the smoothness penalty on second differences across the knots (zero ends
    included), the heading's scaled to mm at the object's ends.
    """
    n, k = basis.shape
    gram = basis.T @ basis / n
    weights = geo.l0 * geo.length * np.cos(geo.pitch) ** 2 / 2.0
    gram_heading = basis.T @ (weights[:, None] * basis) / n
    second = np.diff(np.eye(k + 2), n=2, axis=0)[:, 1:-1]
    smooth = SMOOTHNESS_WEIGHT * (second.T @ second) / k
    return 2.0 * gram + smooth, gram_heading + (0.5 * geo.l0) ** 2 * smooth


def _solve(cell, geo: _Geometry, basis: np.ndarray, weights: tuple[np.ndarray, np.ndarray], points: list[int],
           ref_joints: np.ndarray, bands: dict[str, _Band], guess: np.ndarray, station=None,
           planes: list | None = None, targets: np.ndarray | None = None) -> tuple[str, np.ndarray, int]:
    """One ipopt solve; returns its return status, the knot corrections (K, 4) and iterations.

    ``planes`` (:class:`planner.repair.clearance.Separation`, at samples among ``points``) keep
    the station's pairs ``targets`` (P,) mm apart."""
    import casadi as ca  # slow to import: only where a path needs repair

    n, k = basis.shape
    opti = ca.Opti()
    dm = opti.variable(k, 3)  # mm
    dpsi = opti.variable(k, 1)  # rad
    p = np.asarray(points)
    bp = ca.DM(basis[p])
    # Lifted: the corrections at the constraint points are variables of their own, tied to the
    # knots by linear equalities, so each nonlinear constraint depends on 4 variables only and
    # the Lagrangian's Hessian is block diagonal (cheap to build and factor).
    at_points = opti.variable(p.size, 4)
    opti.subject_to(at_points[:, 0:3] == ca.mtimes(bp, dm))
    opti.subject_to(at_points[:, 3] == ca.mtimes(bp, dpsi))
    opti.set_initial(at_points, basis[p] @ guess)
    mid = ca.DM(geo.mid[p]) + at_points[:, 0:3]
    psi = ca.DM(geo.heading[p]) + at_points[:, 3]
    pitch = ca.DM(geo.pitch[p])
    u = ca.horzcat(ca.cos(pitch) * ca.cos(psi), ca.cos(pitch) * ca.sin(psi), ca.sin(pitch))
    half = 0.5 * geo.l0 * u
    dgamma = at_points[:, 3] * (180.0 / math.pi)
    tcp_za = {"A": mid - half, "B": mid + half}
    joints = {}
    for i, (name, pos) in enumerate((("A", tcp_za["A"]), ("B", tcp_za["B"] - ca.DM(np.tile(cell.b_in_a, (p.size, 1)))))):
        r = cell.robots[name]
        q, reach, radius2 = _symbolic_ik(ca, r, pos, ca.DM(geo.gamma[p, i]) + dgamma, ref_joints[p, 4 * i])
        joints[name] = q
        band = bands[name]
        for j in range(4):
            opti.subject_to(opti.bounded(band.low[j], q[:, j], band.high[j]))
        opti.subject_to(opti.bounded(band.reach_low, reach, band.reach_high))
        opti.subject_to(radius2 >= MIN_RADIUS_MM**2)
    sep.state_separations(ca, opti, station, planes or [], {int(k): row for row, k in enumerate(p)}, joints, tcp_za,
                          targets)

    gram_mid, gram_heading = weights
    cost = ca.trace(ca.mtimes([dm.T, ca.DM(gram_mid), dm])) + ca.mtimes([dpsi.T, ca.DM(gram_heading), dpsi])
    opti.minimize(cost)
    opti.set_initial(dm, guess[:, :3])
    opti.set_initial(dpsi, guess[:, 3])
    options = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.max_iter": MAX_ITERATIONS}
    if planes:  # the planes start far from their optimum: the adaptive barrier needs about half the iterations
        options["ipopt.mu_strategy"] = "adaptive"
    opti.solver("ipopt", options)
    try:
        sol = opti.solve()
        values = np.column_stack([np.reshape(sol.value(dm), (k, 3)), np.reshape(sol.value(dpsi), (k, 1))])
    except RuntimeError:
        values = guess
    stats = opti.stats()
    return str(stats.get("return_status", "unknown")), values, int(stats.get("iter_count", 0))


def _symbolic_ik(ca, robot, pos_in_task, gamma_in_task, jt1_ref_deg: np.ndarray):
    """Closed-form IK (limits.kinematics, eqs. 5-10) in casadi for P poses.

    Returns joints (P, 4) in deg, the wrist distance (P, 1) mm and the squared TCP radius (P, 1)
    mm^2. JT1 is the input path's JT1 plus the (small) angle between the input's and this
    pose's azimuth, so it stays on the input's branch and has no cut along the path.
    """
    links = robot.model.links
    fx, fy, fz, fg = (float(v) for v in robot.task_in_base)
    c, s = math.cos(math.radians(fg)), math.sin(math.radians(fg))
    x = fx + c * pos_in_task[:, 0] - s * pos_in_task[:, 1]  # eq. (1)
    y = fy + s * pos_in_task[:, 0] + c * pos_in_task[:, 1]  # eq. (2)
    z = fz + pos_in_task[:, 2]  # eq. (3)
    gamma_base = fg + gamma_in_task  # eq. (4), deg
    ref = np.radians(jt1_ref_deg)
    cr, sr = ca.DM(np.cos(ref)), ca.DM(np.sin(ref))
    q1 = ca.DM(ref) + ca.atan2(cr * y - sr * x, cr * x + sr * y)  # eq. (5), relative to the input
    radius2 = x * x + y * y
    wrist_r = ca.sqrt(radius2) - links.l3 - links.l5  # eq. (6)
    wrist_z = z - links.l4 + links.l6  # eq. (7)
    d = ca.sqrt(wrist_r * wrist_r + wrist_z * wrist_z)  # eq. (8)
    cos_beta = (links.l1**2 + d * d - links.l2**2) / (2.0 * links.l1 * d)
    cos_beta = ca.fmin(ca.fmax(cos_beta, -1.0 + ACOS_CLAMP), 1.0 - ACOS_CLAMP)
    lower = ca.atan2(wrist_z, wrist_r) + ca.acos(cos_beta)  # eq. (9)
    q2 = 0.5 * math.pi - lower
    q3 = ca.atan2(wrist_z - links.l1 * ca.sin(lower), wrist_r - links.l1 * ca.cos(lower))  # eq. (10)
    q1_deg = q1 * (180.0 / math.pi)
    q4_deg = gamma_base - q1_deg
    joints = ca.horzcat(q1_deg, q2 * (180.0 / math.pi), q3 * (180.0 / math.pi), q4_deg)
    return joints, d, radius2


def _unchanged(a, b, g, status: Status, message: str, iterations: int = 0, solves: int = 0) -> Replanned:
    return Replanned(status, a.copy(), b.copy(), g.copy(), message, 0.0, iterations, solves)


def _ok(a_in, b_in, path: "_Candidate", cell, started, iterations, solves, how: str, station=None) -> Replanned:
    a, b, g, joints = path.a, path.b, path.gamma, path.joints
    dev_a = np.linalg.norm(a - a_in, axis=1)
    dev_b = np.linalg.norm(b - b_in, axis=1)
    worst = float(max(dev_a.max(), dev_b.max()))
    at = int(np.argmax(np.maximum(dev_a, dev_b)))
    slack = []
    for i, name in enumerate(ROBOTS):
        lim = cell.robots[name].limits
        q = joints[:, 4 * i: 4 * i + 4]
        room = np.minimum(q - lim.position_min, lim.position_max - q).min(axis=0)
        j = int(np.argmin(room))
        slack.append(f"{name} JT{j + 1} {room[j]:.2f} deg")
    clear = ""
    if station is not None:
        p = int(np.argmin(path.distances.min(axis=0)))
        clear = (f"; least distance {sep.pair_words(station, p)} {path.distances[:, p].min():.1f} mm "
                 f"(clearance {station.clearance_mm:g} mm)")
    message = (f"path moved by at most {worst:.1f} mm (robot A {dev_a.max():.1f} mm, robot B "
               f"{dev_b.max():.1f} mm, worst at sample {at} of {a.shape[0]}); least room to a limit: "
               f"{', '.join(slack)}{clear}; {how}; {solves} ipopt solve(s), {iterations} iterations, "
               f"{time.perf_counter() - started:.2f} s")
    return Replanned(Status.OK, a, b, g, message, worst, iterations, solves)


def _position_bounds(cell: Cell) -> tuple[np.ndarray, np.ndarray]:
    """Both robots' joint ranges as (8,) arrays, columns A.jt1..B.jt4 (deg)."""
    return (np.concatenate([cell.robots[n].limits.position_min for n in ROBOTS]),
            np.concatenate([cell.robots[n].limits.position_max for n in ROBOTS]))
