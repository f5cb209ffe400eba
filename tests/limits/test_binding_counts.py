"""binding() counts the samples each limit sets with np.bincount: the same shares as counting
row by row, the spec's rule written here as a plain loop (the highest use at each sample sets
the pace if it is at least BINDING_USE, else no limit does)."""

import numpy as np

from coordmotion.limits.binding import binding
from coordmotion.limits.tolerances import BINDING_USE


def by_rows(uses: dict) -> list[dict]:
    keys = list(uses)
    m = len(next(iter(uses.values())))
    counts: dict = {}
    for k in range(m):
        values = [uses[key][k] for key in keys]
        best = int(np.argmax(values))
        key = keys[best] if values[best] >= BINDING_USE else (None, None, "none")
        counts[key] = counts.get(key, 0) + 1
    entries = [{"robot": r, "joint": j, "kind": kind, "share": round(n / m, 4)} for (r, j, kind), n in counts.items()]
    return sorted(entries, key=lambda e: (-e["share"], e["kind"], e["robot"] or "", e["joint"] or 0))


def test_shares_match_the_row_by_row_count():
    rng = np.random.default_rng(13)
    for m in (1, 7, 5000):
        uses = {("A", 1, "velocity"): rng.uniform(0.0, 1.0, m), ("B", 4, "acceleration"): rng.uniform(0.0, 1.0, m),
                (None, None, "pace"): rng.uniform(0.0, 1.02, m), ("A", 2, "jerk"): np.full(m, 0.5)}
        got = binding(uses)
        assert got == by_rows(uses)
        assert abs(sum(e["share"] for e in got) - 1.0) < 1e-3


def test_every_sample_idle_is_one_none_entry():
    uses = {("A", 1, "velocity"): np.full(10, 0.1), (None, None, "pace"): np.full(10, 0.2)}
    assert binding(uses) == [{"robot": None, "joint": None, "kind": "none", "share": 1.0}]
