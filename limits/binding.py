"""What sets the cycle time (contract v1.1, "What limits the cycle time").

At each sample of a program, the limit with the highest use (value / limit) is the one that
sets the pace there if that use is at least :data:`~limits.tolerances.BINDING_USE`; otherwise
no limit does (kind "none": time left on the table). ``share`` is the fraction of the
program's samples each limit sets, largest first; the shares add up to 1.

:func:`program_binding` is what the planner calls (in blocks of rows, whatever the program's
length); :func:`joint_uses` and :func:`binding` are the same rule over whole arrays, kept as the
readable form the blocked one is tested against.
"""

from __future__ import annotations

import numpy as np

from coordmotion.limits.checks import PairLimits, finite_differences, rates_at_times
from coordmotion.limits.models import JOINT_COUNT
from coordmotion.limits.tolerances import BINDING_USE

#: A key of a use: (robot or None, joint 1..4 or None, kind).
Key = tuple


def joint_uses(joints_deg: np.ndarray, limits: PairLimits, sample_time: float) -> dict[Key, np.ndarray]:
    """Use of every joint's velocity, acceleration and (where set) jerk limit per row (M,).

    The checker's finite differences (rest before the first row), the value at row k being the
    one stamped with time k * sample_time.
    """
    m = joints_deg.shape[0]
    v, a, j = finite_differences(joints_deg, sample_time)
    values = {"velocity": v, "acceleration": a, "jerk": j}
    return {(robot, col % JOINT_COUNT + 1, kind): np.abs(values[kind][:m, col]) / limit
            for robot, col, kind, limit in _limited_columns(limits)}


def binding(uses: dict[Key, np.ndarray]) -> list[dict]:
    """Shares of the program's samples each limit sets, largest first, as report entries."""
    keys = list(uses)
    table = np.vstack([uses[k] for k in keys])             # (L, M)
    per_key, idle = _top_counts(table, len(keys))
    return _entries(keys, per_key, idle, table.shape[1])


#: Rows per block of :func:`program_binding`: the block's (rows, 8) differences and its (L, rows)
#: table of uses stay a few MB, whatever the program's length.
BINDING_BLOCK_ROWS = 4096


def program_binding(joints_deg: np.ndarray, limits: PairLimits, sample_time: float,
                    extra: dict[Key, np.ndarray] | None = None, block_rows: int = BINDING_BLOCK_ROWS) -> list[dict]:
    """``binding(joint_uses(...) | extra)`` in blocks of rows: the same entries, to the last bit.

    Every use is the same float as in :func:`joint_uses` (the block's rates by
    :func:`~limits.checks.rates_at_times`, the rule of finite_differences), and the
    keys keep their order, so each row's top limit and ties fall the same way. ``extra``: further
    uses per row (M,), e.g. the pace cap's, after the joints' keys.
    """
    q = np.asarray(joints_deg, dtype=np.float64)
    m = q.shape[0]
    joint_keys = list(_limited_columns(limits))
    extra = extra or {}
    keys = [(robot, col % JOINT_COUNT + 1, kind) for robot, col, kind, _ in joint_keys] + list(extra)
    per_key = np.zeros(len(keys), dtype=np.int64)
    idle = 0
    for first in range(0, m, block_rows):
        last = min(first + block_rows, m)
        rows = last - first
        values = dict(zip(("velocity", "acceleration", "jerk"), rates_at_times(q, first, last, sample_time)))
        table = np.empty((len(keys), rows))
        for i, (_, col, kind, limit) in enumerate(joint_keys):
            np.divide(np.abs(values[kind][:, col]), limit, out=table[i])
        for i, key in enumerate(extra, start=len(joint_keys)):
            table[i] = extra[key][first:last]
        counts, block_idle = _top_counts(table, len(keys))
        per_key += counts
        idle += block_idle
    return _entries(keys, per_key, idle, m)


def _limited_columns(limits: PairLimits):
    """(robot, column 0..7, kind, limit) of every finite limit, in :func:`joint_uses`'s order."""
    for kind, limit in (("velocity", limits.velocity), ("acceleration", limits.acceleration),
                        ("jerk", limits.jerk)):
        for col in range(2 * JOINT_COUNT):
            if not np.isinf(limit[col]):  # no limit on this joint: it sets nothing
                yield "AB"[col // JOINT_COUNT], col, kind, limit[col]


def _top_counts(table: np.ndarray, n_keys: int) -> tuple[np.ndarray, int]:
    """Samples per top key of a (L, rows) table of uses (np.bincount, not a Python loop over the
    rows), and the samples where no use reaches BINDING_USE."""
    top = np.argmax(table, axis=0)
    active = table[top, np.arange(table.shape[1])] >= BINDING_USE
    per_key = np.bincount(top[active], minlength=n_keys)
    return per_key, table.shape[1] - int(per_key.sum())


def _entries(keys: list[Key], per_key: np.ndarray, idle: int, m: int) -> list[dict]:
    counts: dict[Key, int] = {keys[i]: int(n) for i, n in enumerate(per_key.tolist()) if n}
    if idle:
        counts[(None, None, "none")] = idle
    entries = [{"robot": r, "joint": j, "kind": kind, "share": round(n / m, 4)}
               for (r, j, kind), n in counts.items()]
    return sorted(entries, key=lambda e: (-e["share"], e["kind"], e["robot"] or "", e["joint"] or 0))
