"""Least and greatest value of each row of a (rows, few columns) array.

numpy's ``min(axis=1)`` on rows of 8 or 16 floats reduces row by row and costs about seven times
a column-by-column np.minimum over the whole array; min and max are exact in any order (NaN
propagates in both), so the numbers are the same.
"""

from __future__ import annotations

import numpy as np


def row_min(a: np.ndarray) -> np.ndarray:
    """(R,) least value of each row of a (R, C), C >= 1."""
    return _rows(np.minimum, a)


def row_max(a: np.ndarray) -> np.ndarray:
    """(R,) greatest value of each row of a (R, C), C >= 1."""
    return _rows(np.maximum, a)


def _rows(op, a):
    out = a[:, 0].copy()
    for j in range(1, a.shape[1]):
        op(out, a[:, j], out=out)
    return out
