"""What sets the cycle time (contract v1.1, "What limits the cycle time").

At each sample of a program, the limit with the highest use (value / limit) is the one that
sets the pace there if that use is at least :data:`~limits.tolerances.BINDING_USE`; otherwise
no limit does (kind "none": time left on the table). ``share`` is the fraction of the
program's samples each limit sets, largest first; the shares add up to 1.
"""

from __future__ import annotations

import numpy as np

from limits.checks import PairLimits, finite_differences
from limits.models import JOINT_COUNT
from limits.tolerances import BINDING_USE

#: A key of a use: (robot or None, joint 1..4 or None, kind).
Key = tuple


def joint_uses(joints_deg: np.ndarray, limits: PairLimits, sample_time: float) -> dict[Key, np.ndarray]:
    """Use of every joint's velocity, acceleration and (where set) jerk limit per row (M,).

    The checker's finite differences (rest before the first row), the value at row k being the
    one stamped with time k * sample_time.
    """
    m = joints_deg.shape[0]
    v, a, j = finite_differences(joints_deg, sample_time)
    out = {}
    for kind, values, limit in (("velocity", v, limits.velocity), ("acceleration", a, limits.acceleration),
                                ("jerk", j, limits.jerk)):
        for col in range(2 * JOINT_COUNT):
            if np.isinf(limit[col]):  # no limit on this joint: it sets nothing
                continue
            robot, joint = "AB"[col // JOINT_COUNT], col % JOINT_COUNT + 1
            out[(robot, joint, kind)] = np.abs(values[:m, col]) / limit[col]
    return out


def binding(uses: dict[Key, np.ndarray]) -> list[dict]:
    """Shares of the program's samples each limit sets, largest first, as report entries."""
    keys = list(uses)
    table = np.vstack([uses[k] for k in keys])             # (L, M)
    top = np.argmax(table, axis=0)
    active = table[top, np.arange(table.shape[1])] >= BINDING_USE
    m = table.shape[1]
    # samples per top key (np.bincount, not a Python loop over the rows), and the idle ones
    per_key = np.bincount(top[active], minlength=len(keys))
    counts: dict[Key, int] = {keys[i]: int(n) for i, n in enumerate(per_key.tolist()) if n}
    if m - int(per_key.sum()):
        counts[(None, None, "none")] = m - int(per_key.sum())
    entries = [{"robot": r, "joint": j, "kind": kind, "share": round(n / m, 4)}
               for (r, j, kind), n in counts.items()]
    return sorted(entries, key=lambda e: (-e["share"], e["kind"], e["robot"] or "", e["joint"] or 0))
