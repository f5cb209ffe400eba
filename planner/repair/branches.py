"""The one JT1/JT4 branch chooser: whole turns that bring a joint column inside its range.

JT1 and JT4 are angles: q and q + 360 k deg are the same pose (eqs. 5 and 10 of the paper
give them modulo a turn). Where a column of the joint path leaves its range, the same physical
path may be taken k turns further. The rule, used by the path repair and by the re-planner:
the ends (start and goal samples) inside the range first, then the least excess over the
whole column, then the fewest turns; an excess counts as lower only by more than
:data:`~limits.tolerances.BRANCH_TIE_DEG`, so round-off never flips a branch.
"""

from __future__ import annotations

import numpy as np

from coordmotion.limits.tolerances import BRANCH_TIE_DEG

#: Columns of a pair's joint rows that are angles about a vertical axis: A.jt1, A.jt4, B.jt1, B.jt4.
TURN_COLUMNS = (0, 3, 4, 7)
#: Whole turns tried, fewest first: ties keep the nearer branch.
TURNS = (0, -1, 1, -2, 2)


def _excess(values: np.ndarray, lo: float, hi: float) -> float:
    return float(np.maximum(np.maximum(lo - values, values - hi), 0.0).max())


def branch_turns(column: np.ndarray, lo: float, hi: float) -> int:
    """Whole turns k for one joint column (N,) deg so that column + 360 k fits [lo, hi] best."""
    def cost(k: int) -> tuple[float, float]:
        shifted = column + 360.0 * k
        return _excess(shifted[[0, -1]], lo, hi), _excess(shifted, lo, hi)

    best, best_cost = 0, cost(0)
    for k in TURNS[1:]:
        ends, whole = cost(k)
        if ends < best_cost[0] - BRANCH_TIE_DEG or (
                ends <= best_cost[0] + BRANCH_TIE_DEG and whole < best_cost[1] - BRANCH_TIE_DEG):
            best, best_cost = k, (ends, whole)
    return best


def pair_turns(joints: np.ndarray, position_min: np.ndarray, position_max: np.ndarray) -> np.ndarray:
    """Whole turns (8,) per column of joint rows (N, 8); 0 except in :data:`TURN_COLUMNS`."""
    turns = np.zeros(joints.shape[1])
    for col in TURN_COLUMNS:
        turns[col] = branch_turns(joints[:, col], position_min[col], position_max[col])
    return turns


def apply_turns(joints: np.ndarray, turns: np.ndarray) -> np.ndarray:
    """Joint rows (N, 8) taken ``turns`` (8,) whole turns further, column by column."""
    return joints + 360.0 * turns


def choose_branches(joints: np.ndarray, limits) -> tuple[np.ndarray, list[str]]:
    """Joint rows (N, 8) with JT1 and JT4 taken on their best branch (``limits``: a
    :class:`~limits.checks.PairLimits`), and a note per column moved, for the report."""
    turns = pair_turns(joints, limits.position_min, limits.position_max)
    notes = []
    for col in TURN_COLUMNS:
        k = int(turns[col])
        if k:
            lo, hi = limits.position_min[col], limits.position_max[col]
            robot, joint = "AB"[col // 4], col % 4 + 1
            notes.append(f"robot {robot} JT{joint} taken {360 * k:+d} deg (the same pose on "
                         f"another branch), so it stays within {lo:g}..{hi:g} deg")
    out = joints.copy()
    for col in np.flatnonzero(turns):  # only the columns moved: the others keep their bits
        out[:, col] += 360.0 * turns[col]
    return out, notes
