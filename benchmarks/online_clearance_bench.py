"""Benchmark of the online loop's clearance check: ``online_clearance_cycle_us``.

    python benchmarks/online_clearance_bench.py           # medians and spread, for people
    python benchmarks/online_clearance_bench.py --json    # ONE JSON object
    python benchmarks/online_clearance_bench.py --quick   # fewer, shorter runs (a smoke run)

What is timed: ``OnlineStepper.cycle`` (generator step, IK of both robots, every per-cycle check)
on the paper's Table 2 cell (cells/paper_table2.toml), in three variants run interleaved in one
process, so a noisy phase of this shared machine hits all of them alike:

- ``no_clearance``: the loop with the clearance check replaced by one that does nothing (the
  loop as it was before the check existed);
- ``arm_arm``: the cell as bundled: no part, no obstacles, so only arm A - arm B at the default
  clearance of 50 mm (every cell has this pair);
- ``station``: the same cell with the part (300 x 200 mm) and two obstacles, a pallet under the
  set-down place whose top is 30 mm under the part and the flanges, and a conveyor beside the
  start (tests/station.py, the station the tests use): seven pairs, three breaking the clearance.

Each run is a fresh stepper, 500 warm-up cycles, then the rest of the run to its end, 22 781
cycles (``--quick``: 2000), timed as one block (time.perf_counter); the per-cycle time is the
block's mean: the whole motion, near the obstacles and away from them. ``stats``: median of the runs, n,
min, max, spread_rel = (max - min) / median, as benchmarks/run.py has them; the added costs are
medians of per-run differences against ``no_clearance`` of the same round.

Also: ``row_distances_us``, one :class:`limits.clearance.RowDistances` call (every pair
measured, no skipping) on the station's rows, against ``station_distances_one_row_us``, the
vectorised routine called on one row (the online form before this scalar path).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from benchmarks.run import _stats  # noqa: E402 - the runner's statistics, one home
from coordmotion.limits.clearance import RowDistances, station_distances  # noqa: E402
from coordmotion.planner.cell import load_cell  # noqa: E402
from coordmotion.planner.online import OnlineStepper  # noqa: E402
from coordmotion.planner.raw import generate_raw  # noqa: E402

PAPER = ROOT / "cells" / "paper_table2.toml"


class _NoClearance:
    """Stands in for the stepper's ClearanceStepper: checks nothing, finds nothing."""

    new = ()

    def push(self, row) -> bool:
        return True


def cells():
    """The paper cell as bundled, and with the station of tests/station.py (its one home)."""
    from tests.station import paper_station_cell  # noqa: PLC0415

    return load_cell(PAPER), paper_station_cell()


def _cycle_us(cell, cycles: int | None, strip: bool = False, warm: int = 500) -> float:
    """Mean time (us) of one cycle over ``cycles`` cycles after ``warm`` (None: to the run's end)."""
    stepper = OnlineStepper(cell)
    if strip:
        stepper.clearance = _NoClearance()
    for _ in range(warm):
        stepper.cycle()
    count = 0
    t0 = time.perf_counter()
    while (count < cycles) if cycles is not None else not stepper.gen.done:
        stepper.cycle()
        count += 1
    return (time.perf_counter() - t0) / count * 1e6


def bench_cycles(paper, station, repeats: int, cycles: int | None) -> dict:
    runs = {"no_clearance": [], "arm_arm": [], "station": []}
    for _ in range(repeats):
        runs["no_clearance"].append(_cycle_us(paper, cycles, strip=True))
        runs["arm_arm"].append(_cycle_us(paper, cycles))
        runs["station"].append(_cycle_us(station, cycles))
    base = runs["no_clearance"]
    return {
        "online_clearance_cycle_us": {k: _stats(v, cycles_per_run=cycles or "to the end", warmup_cycles=500) for k, v in runs.items()},
        "online_clearance_added_us": {k: _stats([x - b for x, b in zip(runs[k], base)])
                                      for k in ("arm_arm", "station")},
    }


def bench_rows(station, repeats: int, rows: int) -> dict:
    joints = generate_raw(station).trajectory.joints
    picked = joints[np.linspace(0, len(joints) - 1, rows).astype(int)]
    one = RowDistances(station.station)
    scalar, vectorised = [], []
    lists = picked.tolist()
    for _ in range(repeats):
        t0 = time.perf_counter()
        for row in lists:
            one(row)
        scalar.append((time.perf_counter() - t0) / rows * 1e6)
        t0 = time.perf_counter()
        for row in picked[: max(rows // 20, 1)]:
            station_distances(station.station, row[None, :])
        vectorised.append((time.perf_counter() - t0) / max(rows // 20, 1) * 1e6)
    return {"row_distances_us": _stats(scalar, rows_per_run=rows),
            "station_distances_one_row_us": _stats(vectorised, rows_per_run=max(rows // 20, 1))}


def run(quick: bool = False) -> dict:
    paper, station = cells()
    repeats, cycles, rows = (3, 2000, 500) if quick else (9, None, 4000)
    out = bench_cycles(paper, station, repeats, cycles)
    out.update(bench_rows(station, repeats, rows))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quick", action="store_true", help="fewer, shorter runs")
    args = parser.parse_args(argv)
    out = run(args.quick)
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    for group, table in out.items():
        if "median" in table:
            table = {"": table}
        for key, s in table.items():
            print(f"{group}{'.' + key if key else ''}: median {s['median']:.2f} us "
                  f"(n {s['n']}, {s['min']:.2f} .. {s['max']:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
