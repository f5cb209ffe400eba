"""The pace cap of the final program (contract v1.1, "Cycle time"), on the path parameter.

No TCP moves faster than the larger of its programmed speed and its raw speed at that point of
the path; a robot that does not move at a point does not bound the pace there.

The timing follows one path parameter ``s`` (raw seconds) for both robots, so a TCP's speed in
the program is |dp/ds| * ds/dt, and ds/dt = 1 is the raw pace. With |dp/ds| the raw speed
(mm per raw second) the cap reads, per robot R,

    |dp_R/ds| * ds/dt <= max(v_R, |dp_R/ds|)   <=>   ds/dt <= max(1, v_R / |dp_R/ds|)

and the pair's cap is the least over both robots. A robot at rest (|dp/ds| = 0) gives +inf: it
bounds nothing. Where neither robot moves, s must still advance and the joint limits bound it;
the cap is then :data:`~limits.tolerances.PACE_MAX`, so the timing never divides by zero.
"""

from __future__ import annotations

import numpy as np

from coordmotion.limits.binding import program_binding
from coordmotion.limits.checks import PairLimits
from coordmotion.limits.tolerances import PACE_MAX
from coordmotion.planner.cell import Cell
from coordmotion.planner.types import Trajectory


#: Rows per block of :func:`pace_use` (its temporaries a few hundred kB whatever the program).
PACE_BLOCK_ROWS = 4096


def raw_speeds(tcp_paths_mm: list[np.ndarray], grid_s: np.ndarray) -> np.ndarray:
    """Chord speed of each TCP on each raw interval (N-1, R), mm per raw second.

    tcp_paths_mm: one (N, 3) TCP position path per robot (any common frame, mm); grid_s (N,) s.
    """
    steps = np.diff(grid_s)[:, None]
    return np.column_stack([np.linalg.norm(np.diff(p, axis=0), axis=1) for p in tcp_paths_mm]) / steps


def pace_cap(speeds_mm_s: np.ndarray, programmed_mm_s) -> np.ndarray:
    """Cap on ds/dt per raw interval (N-1,) from the raw speeds (N-1, R) and programmed speeds (R,)."""
    v = np.asarray(programmed_mm_s, dtype=float)
    with np.errstate(divide="ignore"):
        per_robot = np.maximum(1.0, np.where(speeds_mm_s > 0, v / speeds_mm_s, np.inf))
    return np.minimum(per_robot.min(axis=1), PACE_MAX)


def speed_caps(speeds_mm_s: np.ndarray, programmed_mm_s) -> np.ndarray:
    """The TCP speed each robot may reach on each raw interval (N-1, R), mm/s: max(v_R, raw)."""
    return np.maximum(np.asarray(programmed_mm_s, dtype=float), speeds_mm_s)


def pace_use(tcp_paths_mm: list[np.ndarray], sample_time: float, path_s: np.ndarray,
             grid_s: np.ndarray, raw_speed_mm_s: np.ndarray, programmed_mm_s) -> np.ndarray:
    """Use of the pace cap per program row (M,): the larger over both robots of the TCP's speed
    (backward difference of its positions (M, 3) at sample_time, mm/s) over its cap there,
    max(programmed, raw speed on the raw piece (N-1, R) that holds the row's path_s (M,) s)."""
    caps_of_piece = speed_caps(raw_speed_mm_s, programmed_mm_s)          # (N-1, R)
    m = path_s.shape[0]
    use = np.empty(m)
    # in blocks of rows (the same value per row: each row's difference, norm and quotient are its
    # own): a whole program's pieces, caps and speeds at once were ~100 B a row at the plan's peak
    for first in range(0, m, PACE_BLOCK_ROWS):
        last = min(first + PACE_BLOCK_ROWS, m)
        piece = np.clip(np.searchsorted(grid_s, path_s[first:last], side="right") - 1, 0, grid_s.shape[0] - 2)
        before = max(first - 1, 0)  # the backward difference of the block's first row
        speed = np.column_stack([np.linalg.norm(np.diff(p[before:last], axis=0), axis=1) / sample_time
                                 for p in tcp_paths_mm])
        if first == 0:  # the first row: at rest before the program
            speed = np.vstack([np.zeros((1, speed.shape[1])), speed])
        use[first:last] = (speed / caps_of_piece[piece]).max(axis=1)
    return use


def binding_of(cell: Cell, program: Trajectory, path_s: np.ndarray, grid_s: np.ndarray,
               raw_speed_mm_s: np.ndarray) -> list[dict]:
    """What sets the cycle time of a written program (report final.binding), from its rows:
    joint velocity, acceleration, jerk by the checker's differences, the pace cap from FK of the
    rows, their path parameter path_s (M,) s and the path's raw speeds (N-1, 2) on grid_s (N,)."""
    limits = PairLimits.of(cell.robots["A"].limits, cell.robots["B"].limits)
    extra = {}
    if program.joints.shape[0] > 1:
        tcp = [program.tcp[:, 0:3], program.tcp[:, 4:7]]
        extra[(None, None, "pace")] = pace_use(tcp, cell.sample_time, path_s, grid_s, raw_speed_mm_s,
                                               [cell.robots[n].speed for n in "AB"])
    # in blocks of rows: the whole program's uses at once were ~400 B a row, the plan's peak
    return program_binding(program.joints, limits, cell.sample_time, extra)
