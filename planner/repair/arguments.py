"""Validation of the timing's arguments: a raw path, its limits and pace cap. Bad values raise
ValueError naming the argument and showing what was given."""

from __future__ import annotations

import math

import numpy as np

from coordmotion.limits.tolerances import PACE_MAX

#: Joints in a program row: A.jt1..jt4, B.jt1..jt4.
N_JOINTS = 8


def check_limit(name: str, value, n: int = N_JOINTS) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}: {value!r}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"{name} must be finite and positive, got {arr.tolist()}")
    return arr


def check_positive(name: str, value) -> float:
    val = float(value)
    if not math.isfinite(val) or val <= 0:
        raise ValueError(f"{name} must be finite and positive, got {value!r}")
    return val


def check_pace(pace, n_pieces: int) -> np.ndarray:
    """The pace cap on ds/dt per raw piece (n_pieces,): a scalar for the whole path or one value
    per piece, each > 0 (+inf: no cap), clipped at PACE_MAX (see planner.repair.pace)."""
    arr = np.asarray(pace, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n_pieces, float(arr))
    if arr.shape != (n_pieces,):
        raise ValueError(f"pace must be a number or have shape ({n_pieces},), got {arr.shape}")
    if np.any(np.isnan(arr)) or np.any(arr <= 0):
        raise ValueError(f"pace must be positive (inf for no cap), got min {np.nanmin(arr)!r}")
    return np.minimum(arr, PACE_MAX)


def check_path(path_deg, grid_s) -> tuple[np.ndarray, np.ndarray]:
    """Validate a raw path: path_deg (N, 8) deg, grid_s (N,) s strictly increasing, N >= 2."""
    path = np.asarray(path_deg, dtype=float)
    grid = np.asarray(grid_s, dtype=float)
    if path.ndim != 2 or path.shape[1] != N_JOINTS:
        raise ValueError(f"path_deg must have shape (N, {N_JOINTS}), got {path.shape}")
    if path.shape[0] < 2:
        raise ValueError(f"path_deg needs N >= 2 samples, got N = {path.shape[0]}")
    if grid.shape != (path.shape[0],):
        raise ValueError(f"grid_s must have shape ({path.shape[0]},), got {grid.shape}")
    if not (np.all(np.isfinite(path)) and np.all(np.isfinite(grid))):
        raise ValueError("path_deg and grid_s must be finite")
    steps = np.diff(grid)
    if np.any(steps <= 0):
        bad = int(np.argmax(steps <= 0))
        raise ValueError(f"grid_s must increase strictly; grid_s[{bad}:{bad + 2}] = "
                         f"{grid[bad:bad + 2].tolist()}")
    return path, grid


def check_interpolant(pp, path: np.ndarray, grid: np.ndarray):
    """An interpolant given by the caller must be the one of this path (N, 8) on grid (N,) s."""
    same = pp.x.shape == grid.shape and np.array_equal(pp.x, grid) and \
        (pp.y is path or np.array_equal(pp.y, path))
    if not same:
        raise ValueError("path: an interpolant of another path or grid than path_deg and grid_s; "
                         "build it from the same ones (pchip_path(path_deg, grid_s))")
    return pp
