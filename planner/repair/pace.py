"""The pace cap of the final program (contract v1.1, "Cycle time"), on the path parameter.

No TCP moves faster than the larger of its programmed speed and its raw speed at that point of
the path; a robot that does not move at a point does not bound the pace there.

The timing follows one path parameter ``s`` (raw seconds) for both robots, so a TCP's speed in
the program is |dp/ds| * ds/dt, and ds/dt = 1 is the raw pace. "That point of the path" is the
path parameter: the raw run's time s. On a path the repair kept, the raw speed there is the
path's own |dp/ds| (mm per raw second), the chord of the raw interval holding s where the path
was made dense (:func:`raw_interval_speeds`). On a path the repair re-planned (joint-range or
clearance: :mod:`planner.repair.replan` bends the path sample by sample, keeping every sample's
s), |dp/ds| of the bent path is no raw speed: the spline correction may sweep a TCP along a
short stretch of s far faster than the raw run ever moved (a beam lifted over a post: 673 mm/s
at ds/dt = 1, where both robots were programmed and ran at 100 mm/s). The raw speed there is
then the speed of the path before the re-plan at the same s, ``raw_R`` below, and the cap
bounds the bent path's own speed ``path_R`` = |dp_R/ds|. Per robot R,

    path_R * ds/dt <= max(v_R, raw_R)   <=>   ds/dt <= max(v_R, raw_R) / path_R

and the pair's cap is the least over both robots. On a kept path (raw_R = path_R) this is
max(1, v_R / raw_R), the same float. A robot whose path does not move there (path_R = 0) gives
+inf: it bounds nothing. Where neither robot moves, s must still advance and the joint limits
bound it; the cap is then :data:`~limits.tolerances.PACE_MAX`, so the timing never divides by
zero.
"""

from __future__ import annotations

import numpy as np

from coordmotion.limits.binding import program_binding
from coordmotion.limits.checks import PairLimits
from coordmotion.limits.tolerances import PACE_MAX, PACE_ROW_SLACK
from coordmotion.planner.cell import Cell
from coordmotion.planner.types import BindingEntry, Trajectory


#: Rows per block of :func:`pace_use` (its temporaries a few hundred kB whatever the program).
PACE_BLOCK_ROWS = 4096


def raw_speeds(tcp_paths_mm: list[np.ndarray], grid_s: np.ndarray) -> np.ndarray:
    """Chord speed of each TCP on each raw interval (N-1, R), mm per raw second.

    tcp_paths_mm: one (N, 3) TCP position path per robot (any common frame, mm); grid_s (N,) s.
    """
    steps = np.diff(grid_s)[:, None]
    return np.column_stack([np.linalg.norm(np.diff(p, axis=0), axis=1) for p in tcp_paths_mm]) / steps


def raw_interval_speeds(tcp_paths_mm: list[np.ndarray], grid_s: np.ndarray, raw_grid_s: np.ndarray) -> np.ndarray:
    """The raw speed at each piece of a path on ``grid_s`` (N,) s, made dense from the raw run's
    ``raw_grid_s`` (n,) s (every raw sample kept): each piece takes the chord speed of the raw
    interval that holds it, the path's positions at two raw samples over the raw period
    (N-1, R), mm/s. On the raw grid itself: :func:`raw_speeds`.

    The raw run's speed between its samples is that chord: the cubic the path is made dense with
    (:func:`planner.repair.rigid.densify`) is a reconstruction between them, faster than the
    chord on part of each interval (by up to 1 % on a 20 ms cell), and its own speed taken as the
    raw one let the program run that much faster than the raw run there.
    """
    if grid_s is raw_grid_s or grid_s.shape == raw_grid_s.shape:
        return raw_speeds(tcp_paths_mm, grid_s)
    at_raw = np.rint(np.interp(raw_grid_s, grid_s, np.arange(grid_s.shape[0]))).astype(np.int64)
    coarse = raw_speeds([p[at_raw] for p in tcp_paths_mm], raw_grid_s)
    return np.repeat(coarse, np.diff(at_raw), axis=0)


def pace_cap(path_speeds_mm_s: np.ndarray, programmed_mm_s, raw_speeds_mm_s: np.ndarray | None = None) -> np.ndarray:
    """Cap on ds/dt per raw interval (N-1,): per robot max(v_R, raw_R) / path_R, the least of both.

    path_speeds_mm_s (N-1, R): the timed path's own TCP speeds |dp/ds| (:func:`raw_speeds` of
    it); programmed_mm_s (R,); raw_speeds_mm_s (N-1, R): the raw speeds at the same s (those of
    the path before a re-plan), or None where the path is the raw one (raw = path).
    """
    raw = path_speeds_mm_s if raw_speeds_mm_s is None else raw_speeds_mm_s
    allowed = speed_caps(raw, programmed_mm_s)
    with np.errstate(divide="ignore"):
        per_robot = np.where(path_speeds_mm_s > 0, allowed / path_speeds_mm_s, np.inf)
    return np.minimum(per_robot.min(axis=1), PACE_MAX)


def speed_caps(speeds_mm_s: np.ndarray, programmed_mm_s) -> np.ndarray:
    """The TCP speed each robot may reach on each raw interval (N-1, R), mm/s: max(v_R, raw)."""
    return np.maximum(np.asarray(programmed_mm_s, dtype=float), speeds_mm_s)


def pace_use(tcp_paths_mm: list[np.ndarray], sample_time: float, path_s: np.ndarray,
             grid_s: np.ndarray, raw_speed_mm_s: np.ndarray, programmed_mm_s) -> np.ndarray:
    """Use of the pace cap per program row (M,): the larger over both robots of the TCP's speed
    (backward difference of its positions (M, 3) at sample_time, mm/s) over its cap along the
    stretch of path the row covers: the largest max(programmed, raw speed) over the raw pieces
    (N-1, R) from the previous row's path_s to this row's (M,) s.

    The backward difference is the TCP's mean speed over the row's period, so it is measured
    against the cap over the same stretch: a program at its cap everywhere, on a stretch where
    the cap falls (a raw run slowing down while faster than programmed), has a mean speed above
    the cap at the row's end (1.0097 on a 20 ms cell, 1.0029 at the start of a 1 ms one) and
    none above the largest cap it passed.
    """
    caps = speed_caps(raw_speed_mm_s, programmed_mm_s)                  # (N-1, R)
    caps = np.vstack([caps, caps[-1:]])  # a row past the last piece: reduceat's end index
    m = path_s.shape[0]
    use = np.empty(m)
    # in blocks of rows (the same value per row: each row's difference, norm and quotient are its
    # own): a whole program's pieces, caps and speeds at once were ~100 B a row at the plan's peak
    for first in range(0, m, PACE_BLOCK_ROWS):
        last = min(first + PACE_BLOCK_ROWS, m)
        before = max(first - 1, 0)  # the backward difference of the block's first row
        piece = np.clip(np.searchsorted(grid_s, path_s[before:last], side="right") - 1, 0, grid_s.shape[0] - 2)
        speed = np.column_stack([np.linalg.norm(np.diff(p[before:last], axis=0), axis=1) / sample_time
                                 for p in tcp_paths_mm])
        if first == 0:  # the first row: at rest before the program, its stretch its own piece
            speed = np.vstack([np.zeros((1, speed.shape[1])), speed])
            piece = np.r_[piece[:1], piece]
        lo, hi = np.minimum(piece[:-1], piece[1:]), np.maximum(piece[:-1], piece[1:])
        span = np.maximum.reduceat(caps, np.column_stack([lo, hi + 1]).ravel(), axis=0)[::2]
        use[first:last] = (speed / span).max(axis=1)
    return use


def pace_lowered(pace: np.ndarray, use: np.ndarray, path_s: np.ndarray, grid_s: np.ndarray) -> np.ndarray:
    """The pace cap (N-1,) lowered on the raw pieces a program row over its cap covers: each such
    piece scaled by (1 - PACE_ROW_SLACK) / use of the worst row over it (``use`` (M,) of
    :func:`pace_use`, rows at ``path_s`` (M,) s on ``grid_s`` (N,)); every other piece as it was.
    The timing then keeps those rows' mean speed within the cap the rows are measured against."""
    over = np.flatnonzero(use > 1.0 + PACE_ROW_SLACK)
    factor = np.ones(pace.shape[0])
    if over.size == 0:
        return pace
    piece = np.clip(np.searchsorted(grid_s, path_s, side="right") - 1, 0, grid_s.shape[0] - 2)
    before = piece[np.maximum(over - 1, 0)]
    for lo, hi, u in zip(np.minimum(before, piece[over]), np.maximum(before, piece[over]), use[over]):
        factor[lo:hi + 1] = np.minimum(factor[lo:hi + 1], (1.0 - PACE_ROW_SLACK) / u)
    return pace * factor


def binding_of(cell: Cell, program: Trajectory, path_s: np.ndarray, grid_s: np.ndarray,
               raw_speed_mm_s: np.ndarray, use: np.ndarray | None = None) -> tuple[BindingEntry, ...]:
    """What sets the cycle time of a written program (report final.binding), from its rows:
    joint velocity, acceleration, jerk by the checker's differences, the pace cap from FK of the
    rows, their path parameter path_s (M,) s and the path's raw speeds (N-1, 2) on grid_s (N,);
    ``use``: the rows' :func:`pace_use` where the caller has it already (the timing's check)."""
    limits = PairLimits.of(cell.robots["A"].limits, cell.robots["B"].limits)
    extra = {}
    if program.joints.shape[0] > 1:
        if use is None:
            tcp = [program.tcp[:, 0:3], program.tcp[:, 4:7]]
            use = pace_use(tcp, cell.sample_time, path_s, grid_s, raw_speed_mm_s,
                           [cell.robots[n].speed for n in "AB"])
        extra[(None, None, "pace")] = use
    # in blocks of rows: the whole program's uses at once were ~400 B a row, the plan's peak
    return tuple(BindingEntry(**e) for e in program_binding(program.joints, limits, cell.sample_time, extra))
