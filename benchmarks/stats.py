"""The benchmarks' statistics, one home: the runner (run.py) and each benchmark of its own
(clearance_bench.py, online_clearance_bench.py, ...) summarise their timings with :func:`stats`,
so a benchmark imports this rather than the runner that imports it."""

from __future__ import annotations

import statistics


def stats(samples: list[float], **extra) -> dict:
    """The median, count, min, max and relative spread ((max - min) / median) of ``samples``,
    with ``extra`` keys (what was timed) beside them."""
    med = statistics.median(samples)
    out = {"median": med, "n": len(samples), "min": min(samples), "max": max(samples),
           "spread_rel": (max(samples) - min(samples)) / med if med else None}
    out.update(extra)
    return out
