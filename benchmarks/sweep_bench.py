"""Sweep engine benchmark: points per second with 1 and 2 workers, and the pool's overhead.

    python benchmarks/sweep_bench.py            # JSON on stdout (~1-2 min on 2 cores)
    python benchmarks/sweep_bench.py --quick    # smoke run, a few seconds

The points are the paper cell (cells/paper_table2.toml) with robot B's base moved along Y, all
checked with repair. Keys:

- ``sweep_inprocess_s_per_point``: run_point in this process, warm (imports done), one after
  another: the cost of the check itself.
- ``sweep_points_per_s_1w`` / ``_2w``: points / wall time of the local pool with 1 / 2 worker
  processes, pool start included (a fresh pool each run; the forkserver that forks the workers
  is started once per process, as in one ``coordmotion sweep`` run, and that first start is
  reported apart as ``sweep_forkserver_start_s``).
- ``sweep_overhead_1w``: pool time per point / in-process time per point, goal <= 1.10 (both
  sides with one BLAS thread, as the pool's workers run).
- ``sweep_speedup_2w``: points_per_s_2w / points_per_s_1w (at most 2 on 2 cores, less when the
  machine is shared).

Runs are interleaved (in-process, 1 worker, 2 workers, repeated 5 times: with 3 the overhead's
median moved by 0.05 between runs, its spread 0.96..1.41) so a slow phase of a shared
machine hits all three alike; every key is a median, ``stats`` gives n, min, max and the
relative spread (max - min) / median.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

# The pool's workers run with one BLAS thread (planner/sweep/one_thread.py); the in-process side
# must too, or the ratio measures BLAS threading instead of the engine. Before numpy is imported.
import coordmotion.planner.sweep.one_thread  # noqa: E402,F401

from coordmotion.planner.cell import load_cell  # noqa: E402
from coordmotion.planner.sweep.engines import run_pool  # noqa: E402
from coordmotion.planner.sweep.grid import Point  # noqa: E402
from coordmotion.planner.sweep.point import run_point  # noqa: E402

PAPER = ROOT / "cells" / "paper_table2.toml"
GOALS = {"sweep_overhead_1w": ("<=", 1.10)}


def bench_points(n: int) -> list[Point]:
    """n copies of the paper cell, robot B's base at n places 50 mm apart along Y (all go)."""
    import tomllib

    data = tomllib.loads(PAPER.read_text(encoding="utf-8"))
    load_cell(PAPER)  # the bench needs a valid cell
    out = []
    for i in range(n):
        d = json.loads(json.dumps(data))
        d["robots"]["B"]["task_frame"][1] += 50.0 * i
        out.append(Point(i, (d["robots"]["B"]["task_frame"][1],), d, str(PAPER), "paper"))
    return out


def timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def stats(values: list[float]) -> dict:
    med = statistics.median(values)
    return {"n": len(values), "median": med, "min": min(values), "max": max(values),
            "spread": (max(values) - min(values)) / med if med else None}


def run(quick: bool = False) -> dict:
    n, repeats = (2, 1) if quick else (6, 5)
    pts = bench_points(n)
    for p in pts[:1]:  # warm-up: imports and caches of this process
        run_point(p.index, p.cell_data, p.cell_path, p.default_name)
    start = timed(lambda: run_pool(pts[:1], lambda r: None, workers=1))  # starts the forkserver
    inproc, pool1, pool2 = [], [], []
    for _ in range(repeats):
        inproc.append(timed(lambda: [run_point(p.index, p.cell_data, p.cell_path, p.default_name) for p in pts]) / n)
        pool1.append(timed(lambda: run_pool(pts, lambda r: None, workers=1)) / n)
        pool2.append(timed(lambda: run_pool(pts, lambda r: None, workers=2)) / n)
    overhead = [p / i for p, i in zip(pool1, inproc)]  # ratios of neighbouring runs
    speedup = [a / b for a, b in zip(pool1, pool2)]
    out = {
        "sweep_points": n,
        "sweep_inprocess_s_per_point": statistics.median(inproc),
        "sweep_points_per_s_1w": 1.0 / statistics.median(pool1),
        "sweep_points_per_s_2w": 1.0 / statistics.median(pool2),
        "sweep_overhead_1w": statistics.median(overhead),
        "sweep_speedup_2w": statistics.median(speedup),
        "sweep_forkserver_start_s": start,
        "cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
        "stats": {"inprocess_s_per_point": stats(inproc), "pool_1w_s_per_point": stats(pool1),
                  "pool_2w_s_per_point": stats(pool2), "overhead_1w": stats(overhead),
                  "speedup_2w": stats(speedup)},
    }
    out["goals"] = {k: {"goal": f"{op} {v}", "met": out[k] <= v if op == "<=" else out[k] >= v}
                    for k, (op, v) in GOALS.items()}
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="a smoke run")
    args = p.parse_args(argv)
    print(json.dumps(run(quick=args.quick), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
