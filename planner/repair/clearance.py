"""Clearance as smooth casadi constraints of the TCP path, for the re-plan (casadi adapter).

The distances of :mod:`limits.clearance` are exact but not smooth (a max over faces, a min over
edges), which an interior-point solver cannot follow. The re-plan instead states clearance the
smooth way collision-aware trajectory optimisation does: two convex bodies are at least ``c``
apart if and only if some plane separates them with that margin. With a normal n, |n| <= 1, and an
offset b as extra decision variables at each constrained sample::

    n . v - b - r >= c    for every vertex v of the moving body (a hull of points grown by r)
    b - n . w - r' >= 0   for every vertex w of the other body (grown by r'; a box: its corners, r' = 0)
    1 - n . n     >= 0

Every constraint is polynomial in (n, b) and in the bodies' vertices, and the vertices are smooth
functions of the TCPs: the part's eight corners (the box centred on the TCP-TCP segment, width
horizontal across it, height the third axis, as :mod:`limits.clearance`; smooth while the
segment is neither of zero length nor vertical) and each arm body's two ends, the chain of
:mod:`limits.geometry` written over the closed-form IK (smooth while the TCP keeps off the JT1
axis and the arm is neither stretched nor folded, which the re-plan's reach constraints keep).
The condition is exact, not an approximation: the best such margin over (n, b) is the distance
between the hulls (tests/planner/repair/test_clearance_replan.py solves for it and compares with
the closed forms); the station model is docs/station-geometry.md.

Supported pairs: each moving arm body (lower arm, upper arm, wrist, flange) against each
obstacle, the part against each obstacle, and every body of arm A against every body of arm B
(the columns against each other excepted: they never move). A column against an obstacle does
not move either: where it is too close, the start is too.

casadi is imported by the caller (it is slow to import); these functions take its module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coordmotion.limits.clearance import Obstacle, PartBox, Station
from coordmotion.limits.distances import segment_box, segment_segment
from coordmotion.limits.geometry import POINTS, arm_segments
from coordmotion.limits.models import Links
from coordmotion.limits.tolerances import REPLAN_CLEARANCE_MARGIN_MM
from coordmotion.planner.report.reasons import body_name

#: Gaps a message describes, the worst first.
GAPS_SHOWN = 3
#: Each body's ends among the chain points of :func:`arm_points` (the order of limits.geometry.POINTS).
BODY_ENDS = ((0, 1), (2, 3), (3, 4), (4, 5), (5, 6))


class _NumpyOps:
    """The few casadi functions :func:`part_vertices` uses, for numpy rows (M, 3): so the
    guesses and the body selection use the very corners the constraints do."""

    sqrt = staticmethod(np.sqrt)

    @staticmethod
    def sum2(x):
        return np.sum(x, axis=1, keepdims=True)

    @staticmethod
    def horzcat(*columns):
        return np.hstack([np.broadcast_to(c, columns[0].shape) if np.ndim(c) == 0 else c for c in columns])


NUMPY_OPS = _NumpyOps()


def part_vertices(ca, a_za, b_za, part: PartBox) -> list:
    """The part's eight corners as (M, 3) rows, from TCP rows a_za, b_za (M, 3) in ZA, mm: casadi
    expressions, or numpy arrays with ``ca`` = :data:`NUMPY_OPS`."""
    along = b_za - a_za
    length = ca.sqrt(ca.sum2(along * along))
    u = along / length
    ux, uy, uz = u[:, 0], u[:, 1], u[:, 2]
    flat = ca.sqrt(ux * ux + uy * uy)
    wx, wy = -uy / flat, ux / flat  # across = z x u / |z x u|, horizontal
    across = ca.horzcat(wx, wy, 0.0 * wx)
    third = ca.horzcat(-uz * wy, uz * wx, ux * wy - uy * wx)  # u x across
    centre = (a_za + b_za) / 2.0
    out = []
    for sl in (-1.0, 1.0):
        for sw in (-1.0, 1.0):
            for sh in (-1.0, 1.0):
                out.append(centre + (sl * 0.5) * u * length + (sw * part.width_mm / 2.0) * across
                           + (sh * part.height_mm / 2.0) * third)
    return out


def flange_vertices(ca, tcp_za, l6_mm: float) -> list:
    """A flange capsule's two ends as casadi (1, 3) rows: the TCP and the point l6 above it (mm)."""
    return [tcp_za, tcp_za + ca.horzcat(0.0, 0.0, l6_mm)]


def box_corners(obstacle: Obstacle) -> list[np.ndarray]:
    """An obstacle's eight corners (3,) in ZA, mm."""
    lo, hi = obstacle.min_mm, obstacle.max_mm
    return [np.array([x, y, z]) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]


def separation_of_hulls(ca, vertices: list, radius_mm, others: list, other_radius_mm, normal, offset,
                        clearance_mm) -> list:
    """Constraint expressions (M, 1), each >= 0, that hold iff, row by row, the hull of
    ``vertices`` (each (M, 3)) grown by ``radius_mm`` keeps ``clearance_mm`` from the hull of
    ``others`` (each (M, 3), expressions or numbers) grown by ``other_radius_mm``, with the
    plane (normal (M, 3), offset (M, 1)): the first on its positive side, the other on its
    negative. Radii and clearance: numbers or (M, 1) columns; the clearance may be an
    expression (a margin to maximise)."""
    out = [ca.sum2(normal * v) - offset - radius_mm - clearance_mm for v in vertices]
    out += [offset - ca.sum2(normal * (ca.DM(w) if isinstance(w, np.ndarray) else w)) - other_radius_mm
            for w in others]
    out.append(1.0 - ca.sum2(normal * normal))
    return out


def separation(ca, vertices: list, radius_mm: float, obstacle: Obstacle, normal, offset, clearance_mm) -> list:
    """:func:`separation_of_hulls` for one body (vertices (1, 3)) and an obstacle, plane (1, 3), offset."""
    corners = [w.reshape(1, 3) for w in box_corners(obstacle)]
    return separation_of_hulls(ca, vertices, radius_mm, corners, 0.0, normal, offset, clearance_mm)


def arm_points(ca, links: Links, joints_deg, base2za: np.ndarray) -> list:
    """The chain's seven points (limits.geometry.POINTS) in ZA as casadi (P, 3) expressions, for
    joints (P, 4) deg (casadi): the FK of limits.geometry.arm_points_in_plane, written in casadi."""
    q1, q2, q3 = (joints_deg[:, j] * (math.pi / 180.0) for j in range(3))
    r_elbow = links.l3 + links.l1 * ca.sin(q2)
    z_elbow = links.l4 + links.l1 * ca.cos(q2)
    r_wrist = r_elbow + links.l2 * ca.cos(q3)
    z_wrist = z_elbow + links.l2 * ca.sin(q3)
    r_flange = r_wrist + links.l5
    plane = [(0.0, 0.0), (0.0, links.l4), (links.l3, links.l4), (r_elbow, z_elbow), (r_wrist, z_wrist),
             (r_flange, z_wrist), (r_flange, z_wrist - links.l6)]
    c1, s1 = ca.cos(q1), ca.sin(q1)
    m = np.asarray(base2za, dtype=np.float64)
    out = []
    for r, z in plane:
        x, y = r * c1, r * s1
        out.append(ca.horzcat(*(m[i, 0] * x + m[i, 1] * y + m[i, 2] * z + m[i, 3] for i in range(3))))
    return out


def plane_guess(body: np.ndarray, radius_mm: float, other: np.ndarray, other_radius_mm: float,
                box: Obstacle | None = None) -> tuple[np.ndarray, float]:
    """A starting plane (normal (3,), offset) for :func:`separation_of_hulls`: the unit vector
    from the other body's nearest point to this body's, by sampling the body (vertices (V, 3),
    their edges for two vertices) against the other (a box, or vertices (W, 3)); the offset puts
    the other body, grown, just on the plane's negative side."""
    def samples(v: np.ndarray) -> np.ndarray:
        if len(v) == 2:
            return v[0] + np.linspace(0.0, 1.0, 11)[:, None] * (v[1] - v[0])
        return np.vstack([v, v.mean(axis=0, keepdims=True)])

    mine = samples(np.asarray(body, dtype=np.float64))
    if box is not None:
        near = np.clip(mine, box.min_mm, box.max_mm)
        k = int(np.argmin(np.linalg.norm(mine - near, axis=1)))
        gap = mine[k] - near[k]
    else:
        theirs = samples(np.asarray(other, dtype=np.float64))
        diff = mine[:, None, :] - theirs[None, :, :]
        i, j = np.unravel_index(int(np.argmin(np.linalg.norm(diff, axis=2))), diff.shape[:2])
        gap = diff[i, j]
    size = float(np.linalg.norm(gap))
    normal = gap / size if size > 1e-9 else np.array([0.0, 0.0, 1.0])
    offset = float(np.max(np.asarray(other, dtype=np.float64) @ normal)) + other_radius_mm
    return normal, offset



# --- which separations to state, and what the full-resolution path still lacks (numpy) ---


@dataclass(frozen=True)
class Gap:
    """A pair of bodies under its target at a sample: column ``pair`` of Station.pairs, the
    sample (the worst of a run of such samples) and the least distance there (mm)."""

    pair: int
    index: int
    distance_mm: float


@dataclass(frozen=True)
class Separation:
    """One separating plane to state: at sample ``row``, pair column ``pair``, between
    ``body`` (("A" | "B", body index) or ("part", -1)) and ``other`` (("B", body index) or
    ("obstacle", obstacle index)), with its starting normal (3,) and offset (mm)."""

    row: int
    pair: int
    body: tuple[str, int]
    other: tuple[str, int]
    normal: np.ndarray
    offset: float


def pair_words(station: Station, pair: int) -> str:
    """A pair of Station.pairs in words: "robot B and obstacle 'post'", "the part and ...", "robot A and robot B"."""
    robot, against = station.pairs[pair]
    return f"{body_name(robot)} and {body_name(against)}"


def targets_mm(station: Station, end_distances: np.ndarray) -> np.ndarray:
    """Per pair (P,) the distance the re-plan aims for (mm): the clearance plus
    REPLAN_CLEARANCE_MARGIN_MM, reduced to what the start and goal (``end_distances`` (2, P))
    leave, never under the clearance itself."""
    c = station.clearance_mm
    return np.clip(end_distances.min(axis=0), c, c + REPLAN_CLEARANCE_MARGIN_MM)


def end_problem(station: Station, end_distances: np.ndarray) -> tuple[str, str]:
    """("start" or "goal", which pair is under the clearance there and by how much); ("", "")
    where both ends keep it: the ends are fixed, so no path can mend them."""
    for row, where in ((0, "start"), (1, "goal")):
        under = np.flatnonzero(end_distances[row] < station.clearance_mm)
        if under.size:
            p = int(under[np.argmin(end_distances[row, under])])
            d = float(end_distances[row, p])
            apart = "touch or overlap" if d <= 0.0 else f"are {d:.1f} mm apart"
            return where, f"{pair_words(station, p)} {apart} there, under the clearance {station.clearance_mm:g} mm"
    return "", ""


def gaps(station: Station, distances: np.ndarray, targets: np.ndarray) -> list[Gap]:
    """The worst sample of each run of samples where a pair is under its target (``distances``
    (N, P) mm, ``targets`` (P,) mm), in pair order then path order."""
    out = []
    for p in range(distances.shape[1]):
        under = distances[:, p] < targets[p]
        if not under.any():
            continue
        edges = np.flatnonzero(np.diff(np.r_[0, under.astype(np.int8), 0]))
        for first, end in zip(edges[0::2], edges[1::2]):
            k = first + int(np.argmin(distances[first:end, p]))
            out.append(Gap(p, int(k), float(distances[k, p])))
    return out


def describe_gaps(station: Station, found: list[Gap], a_za: np.ndarray, b_za: np.ndarray) -> str:
    """Where each gap is: the pair, its distance, its sample, how far along the path, the TCPs in ZA."""
    n = a_za.shape[0]
    parts = []
    shown = sorted(found, key=lambda g: g.distance_mm)[:GAPS_SHOWN]  # the worst: a reader acts on those
    for g in shown:
        a, b = a_za[g.index], b_za[g.index]
        parts.append(f"{pair_words(station, g.pair)} {g.distance_mm:.1f} mm apart at sample {g.index} of {n} "
                     f"({100.0 * g.index / max(n - 1, 1):.0f}% along the path, TCP A at ({a[0]:.0f}, {a[1]:.0f}, "
                     f"{a[2]:.0f}), TCP B at ({b[0]:.0f}, {b[1]:.0f}, {b[2]:.0f}) mm in ZA)")
    more = f" and {len(found) - len(shown)} more run(s) of samples too close" if len(found) > len(shown) else ""
    return ", ".join(parts) + more if parts else "every pair keeps the clearance"


def separations(station: Station, rows: list[int], joints: np.ndarray, a_za: np.ndarray, b_za: np.ndarray,
                distances: np.ndarray) -> list[Separation]:
    """The planes to state at samples ``rows`` of a path (joints (N, 8) deg, TCPs (N, 3) in ZA,
    its pair distances (N, P) mm): every supported body pair nearer than the station's horizon
    there, each with a starting plane from the path's own geometry."""
    horizon = station.horizon_mm
    r = np.asarray(rows)
    column = {pair: p for p, pair in enumerate(station.pairs)}
    seg = {"A": arm_segments(station.arm_a.links, joints[r, :4], station.arm_a.base2za),
           "B": arm_segments(station.arm_b.links, joints[r, 4:], station.arm_b.base2za)}  # (R, K, 2, 3)
    radii = {"A": station.arm_a.geometry.radii_mm, "B": station.arm_b.geometry.radii_mm}
    out = []
    sa, sb = seg["A"][:, :, None], seg["B"][:, None, :]  # (R, K, 1, 2, 3), (R, 1, K, 2, 3)
    arm_arm = segment_segment(sa[..., 0, :], sa[..., 1, :], sb[..., 0, :], sb[..., 1, :]) \
        - radii["A"][None, :, None] - radii["B"][None, None, :]
    arm_arm[:, 0, 0] = np.inf  # the columns never move
    for ri, i, j in np.argwhere(arm_arm < horizon):
        normal, offset = plane_guess(seg["A"][ri, i], radii["A"][i], seg["B"][ri, j], radii["B"][j])
        out.append(Separation(rows[ri], column[("A", "B")], ("A", int(i)), ("B", int(j)), normal, offset))
    for o, ob in enumerate(station.obstacles):
        corners = np.array(box_corners(ob))
        for name in "AB":
            moving = seg[name][:, 1:]  # the column never moves
            d = segment_box(moving[..., 0, :], moving[..., 1, :], ob.min_mm, ob.max_mm) - radii[name][1:]
            for ri, k in np.argwhere(d < horizon):
                normal, offset = plane_guess(moving[ri, k], radii[name][k + 1], corners, 0.0, box=ob)
                out.append(Separation(rows[ri], column[(name, f"obstacle:{ob.name}")], (name, int(k) + 1),
                                      ("obstacle", o), normal, offset))
        if station.part is not None:
            p = column[(None, f"obstacle:{ob.name}")]
            for ri in np.flatnonzero(distances[r, p] < horizon):
                row = rows[ri]
                body = np.vstack(part_vertices(NUMPY_OPS, a_za[row:row + 1], b_za[row:row + 1], station.part))
                normal, offset = plane_guess(body, 0.0, corners, 0.0, box=ob)
                out.append(Separation(row, p, ("part", -1), ("obstacle", o), normal, offset))
    return out


def state_separations(ca, opti, station: Station, found: list[Separation], position: dict[int, int],
                      joints: dict[str, object], tcp_za: dict[str, object], targets: np.ndarray) -> None:
    """Add the planes of ``found`` to ``opti``: normals and offsets as variables, started at
    their guesses, each body pair kept ``targets[pair]`` apart. ``position`` maps a sample to
    its row in the symbolic arrays; ``joints`` per robot (P, 4) deg and ``tcp_za`` per robot
    (P, 3) mm, casadi expressions of the decision variables.

    Vectorised: the planes of one kind (an arm body and a box, the part and a box, two arm
    bodies) are one (M, 3) normal and one (M, 1) offset, and their constraints a few (M, 1)
    columns, so the problem's graph grows with the kinds, not with the planes."""
    if not found:
        return
    placement = {"A": station.arm_a, "B": station.arm_b}
    rows = joints["A"].shape[0]
    # every chain point of both arms at every row, stacked: (2 robots x 7 points x P rows, 3)
    chain = ca.vertcat(*(ca.vertcat(*arm_points(ca, placement[n].links, joints[n], placement[n].base2za))
                         for n in "AB"))
    radii = {n: placement[n].geometry.radii_mm for n in "AB"}

    def ends(group: list[Separation], which: str) -> tuple[list, object]:
        """The two ends (M, 3) of each plane's ``which`` body ("body" or "other"), and their radii (M, 1)."""
        side = [getattr(g, which) for g in group]
        out = [chain[[("AB".index(r) * len(POINTS) + BODY_ENDS[k][e]) * rows + position[g.row]
                      for (r, k), g in zip(side, group)], :] for e in range(2)]
        return out, ca.DM([float(radii[r][k]) for r, k in side])

    kinds: dict[str, list[Separation]] = {"box": [], "part": [], "arms": []}
    for sep in found:
        kinds["part" if sep.body[0] == "part" else "box" if sep.other[0] == "obstacle" else "arms"].append(sep)
    for kind, group in kinds.items():
        if not group:
            continue
        m = len(group)
        normal, offset = opti.variable(m, 3), opti.variable(m, 1)
        opti.set_initial(normal, np.array([g.normal for g in group]))
        opti.set_initial(offset, np.array([g.offset for g in group]))
        if kind == "part":
            at = [position[g.row] for g in group]
            vertices, radius = part_vertices(ca, tcp_za["A"][at, :], tcp_za["B"][at, :], station.part), 0.0
        else:
            vertices, radius = ends(group, "body")
        if kind == "arms":
            others, other_radius = ends(group, "other")
        else:
            corners = [box_corners(station.obstacles[g.other[1]]) for g in group]
            others, other_radius = [np.array([c[k] for c in corners]) for k in range(8)], 0.0
        target = ca.DM(targets[[g.pair for g in group]])
        opti.subject_to(ca.vertcat(*separation_of_hulls(ca, vertices, radius, others, other_radius, normal, offset,
                                                        target)) >= 0)
