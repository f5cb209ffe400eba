"""Task frame <-> robot base frame, paper eqs. (1)-(4).

A task frame Z sits in its robot's base frame R by a translation (X, Y, Z) in mm and a rotation
gamma about the vertical in deg: ``task_in_base = (X, Y, Z, gamma)``. A TCP pose
``(x, y, z, gamma)`` in Z maps into R as

    x_R = X + x cos(gamma_Z) - y sin(gamma_Z)     eq. (1)
    y_R = Y + x sin(gamma_Z) + y cos(gamma_Z)     eq. (2)
    z_R = Z + z                                    eq. (3)
    gamma_R = gamma_Z + gamma                      eq. (4)

Both functions take poses of shape (..., 4) in mm and deg and return the same shape.
"""

from __future__ import annotations

import math

import numpy as np


def task2base(task_in_base: np.ndarray, poses_in_task: np.ndarray) -> np.ndarray:
    """TCP poses (..., 4) given in the task frame, expressed in the robot base frame."""
    frame = np.asarray(task_in_base, dtype=np.float64)
    p = np.asarray(poses_in_task, dtype=np.float64)
    c, s = math.cos(math.radians(frame[3])), math.sin(math.radians(frame[3]))
    out = np.empty(p.shape, dtype=np.float64)
    out[..., 0] = frame[0] + c * p[..., 0] - s * p[..., 1]  # eq. (1)
    out[..., 1] = frame[1] + s * p[..., 0] + c * p[..., 1]  # eq. (2)
    out[..., 2] = frame[2] + p[..., 2]  # eq. (3)
    out[..., 3] = frame[3] + p[..., 3]  # eq. (4)
    return out


def base2task(task_in_base: np.ndarray, poses_in_base: np.ndarray) -> np.ndarray:
    """Inverse of :func:`task2base`: poses (..., 4) in the base frame, expressed in the task frame."""
    frame = np.asarray(task_in_base, dtype=np.float64)
    p = np.asarray(poses_in_base, dtype=np.float64)
    c, s = math.cos(math.radians(frame[3])), math.sin(math.radians(frame[3]))
    dx, dy = p[..., 0] - frame[0], p[..., 1] - frame[1]
    out = np.empty(p.shape, dtype=np.float64)
    out[..., 0] = c * dx + s * dy
    out[..., 1] = -s * dx + c * dy
    out[..., 2] = p[..., 2] - frame[2]
    out[..., 3] = p[..., 3] - frame[3]
    return out


def task2base_scalar_of(task_in_base: tuple):
    """:func:`task2base_scalar` bound to one task frame: ``f(x, y, z, gamma) -> (x, y, z, gamma)``
    in the base frame (plain floats; mm, deg), with the frame's cos and sin folded once.

    The online loop's form: a call costs ~0.05 us more than the formulas written inline, where
    computing cos and sin at every call would cost ~0.17 us more per robot and cycle.
    """
    fx, fy, fz, fg = (float(v) for v in task_in_base)
    c, s = math.cos(math.radians(fg)), math.sin(math.radians(fg))

    def to_base(x: float, y: float, z: float, gamma: float) -> tuple:
        return fx + c * x - s * y, fy + s * x + c * y, fz + z, fg + gamma  # eqs. (1)-(4)

    return to_base


def task2base_scalar(task_in_base: tuple, x: float, y: float, z: float, gamma: float) -> tuple:
    """Scalar :func:`task2base` of one pose (plain floats; mm, deg)."""
    return task2base_scalar_of(task_in_base)(x, y, z, gamma)
