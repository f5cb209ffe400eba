"""The rigid-object path: the raw task path, made dense, with the object's length exact.

Repair step 1 (docs/cell-format.md, "Repairs": ``replan``/``rigid-length``): where the
corrector lets the TCP-TCP distance drift beyond ``distance_tolerance``, both TCPs are moved
half the drift each along the line between them, onto the sphere of the initial distance: the
object's length is then exact, its midpoint and direction are the generator's. The path is
first resampled so that the timing's joint-space interpolant stays on the straight TCP lines.
"""

from __future__ import annotations

import math

import numpy as np

from coordmotion.limits.tolerances import MAX_DENSE_SAMPLES, MAX_PATH_STEP_MM
from coordmotion.planner.cell import Cell
from coordmotion.planner.types import Trajectory


def task_path(cell: Cell, raw: Trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A and B TCP positions in ZA (N, 3) mm and both gammas (N, 2) deg of a trajectory."""
    a = raw.tcp[:, 0:3]
    b = raw.tcp[:, 4:7] + cell.b_in_a
    return a.copy(), b.copy(), raw.tcp[:, [3, 7]].copy()


def densify(a_in_za: np.ndarray, b_in_za: np.ndarray, gamma: np.ndarray, grid: np.ndarray,
            max_step_mm: float = MAX_PATH_STEP_MM):
    """The task path resampled (C2 cubic, in ZA) so that no TCP moves more than ``max_step_mm``
    between two samples; returns a, b, gamma and the new grid (raw seconds).

    A fast cell at a long period moves its TCPs centimetres per sample; between such samples a
    joint-space interpolant leaves the straight TCP lines (and the object's length), so the path
    the timing follows is made dense in task space first.
    """
    step = max(float(np.linalg.norm(np.diff(a_in_za, axis=0), axis=1).max(initial=0.0)),
               float(np.linalg.norm(np.diff(b_in_za, axis=0), axis=1).max(initial=0.0)))
    factor = int(min(math.ceil(step / max_step_mm), MAX_DENSE_SAMPLES // max(grid.shape[0], 1)))
    if factor <= 1:
        return a_in_za, b_in_za, gamma, grid
    from scipy.interpolate import CubicSpline

    dense = np.linspace(grid[0], grid[-1], (grid.shape[0] - 1) * factor + 1)
    # C2 in task space: a polyline would put a kink in the joint path at every raw sample, which
    # the jerk-limited timing (a C2 spline through the joints) can only cross slowly
    resample = lambda values: CubicSpline(grid, values, axis=0)(dense)
    return resample(a_in_za), resample(b_in_za), resample(gamma), dense


def rigid_length(a_in_za: np.ndarray, b_in_za: np.ndarray, l0: float) -> tuple[np.ndarray, np.ndarray]:
    """Both TCPs moved half the length drift each along their line, so |B - A| = l0 exactly."""
    v = b_in_za - a_in_za
    length = np.linalg.norm(v, axis=1, keepdims=True)
    u = v / length
    half = 0.5 * (length - l0)
    return a_in_za + half * u, b_in_za - half * u
