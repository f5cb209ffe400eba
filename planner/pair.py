"""Both robots' kinematics at once: IK of a pair's TCP rows, FK of its joint rows.

The one home of the pair's FK/IK: task frame -> base frame (eqs. 1-4, :mod:`planner.frames`)
and the ZD130S closed form (eqs. 5-10, :mod:`limits.kinematics`) for robot A in ZA and robot B
in ZB, columns A.jt1..A.jt4, B.jt1..B.jt4 (docs/cell-format.md, "program.csv").
"""

from __future__ import annotations

import numpy as np

from coordmotion.limits.kinematics import fk, ik
from coordmotion.planner.cell import Cell
from coordmotion.planner.frames import base2task, task2base
from coordmotion.planner.types import Trajectory


def joints_and_status(cell: Cell, tcp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joints (N, 8) and IK statuses (N, 2) of TCP rows (A in ZA, B in ZB), JT1 from 0 deg."""
    joints = np.empty((tcp.shape[0], 8))
    status = np.empty((tcp.shape[0], 2), dtype=np.int8)
    for i, name in enumerate("AB"):  # each robot's IK written into its own columns
        r = cell.robots[name]
        ik(r.model.links, task2base(r.task_in_base, tcp[:, 4 * i: 4 * i + 4]),
           out=(joints[:, 4 * i: 4 * i + 4], status[:, i]))
    return joints, status


def joints_of_path(cell: Cell, a_in_za: np.ndarray, b_in_za: np.ndarray,
                   gamma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint path (N, 8) deg and IK status (N, 2) of a task path: both TCPs (N, 3) mm in ZA and
    both gammas (N, 2) deg; JT1 continuous from 0 deg."""
    tcp = np.column_stack([a_in_za, gamma[:, 0], b_in_za - cell.b_in_a, gamma[:, 1]])
    return joints_and_status(cell, tcp)


#: Rows per block of the FK passes below: their temporaries stay in the CPU cache and none of
#: them grows with the program.
FK_BLOCK_ROWS = 4096


def tcp_of_joints(cell: Cell, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """TCP poses (N, 4) of A in ZA and of B in ZB from joint rows (N, 8), by FK and eqs. (1)-(4)."""
    out = []
    for i, name in enumerate("AB"):
        r = cell.robots[name]
        base = fk(r.model.links, joints[:, 4 * i: 4 * i + 4])
        out.append(base2task(r.task_in_base, base))
    return out[0], out[1]


def _fk_blocks(cell: Cell, joints: np.ndarray):
    """(rows, TCP poses of A in ZA, of B in ZB, distance change) for blocks of joint rows (M, 8)."""
    for first in range(0, joints.shape[0], FK_BLOCK_ROWS):
        rows = slice(first, first + FK_BLOCK_ROWS)
        tcp_a, tcp_b = tcp_of_joints(cell, joints[rows])
        length = np.linalg.norm(tcp_b[:, :3] + cell.b_in_a - tcp_a[:, :3], axis=1)
        yield rows, tcp_a, tcp_b, length - cell.initial_distance_mm


def program_of_joints(cell: Cell, joints: np.ndarray) -> Trajectory:
    """A Trajectory of joint rows (M, 8) whose TCP columns and distance change are FK of them."""
    tcp = np.empty((joints.shape[0], 8))
    change = np.empty(joints.shape[0])
    for rows, tcp_a, tcp_b, dl in _fk_blocks(cell, joints):
        tcp[rows, :4], tcp[rows, 4:], change[rows] = tcp_a, tcp_b, dl
    return Trajectory(cell.sample_time, joints, tcp, change)


def distance_change_of_joints(cell: Cell, joints: np.ndarray) -> np.ndarray:
    """The TCP-TCP distance change (M,) mm by FK of joint rows (M, 8), as program_of_joints gives
    it, without keeping the TCP poses of every row."""
    change = np.empty(joints.shape[0])
    for rows, _, _, dl in _fk_blocks(cell, joints):
        change[rows] = dl
    return change
