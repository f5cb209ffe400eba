"""Cycle time under the contract's v1.1 pace cap, on cells made here (not in the repository).

The paper's Table 2 layout at brisk programmed speeds (300 mm/s A, 500 mm/s B) with a 5 mm
distance tolerance: the corrector settles for seconds over fractions of a millimetre at the
end of the raw run, which the program must cross at what those millimetres cost at the limits.
Every program is re-checked from its CSV by tests/first_principles.py, and its duration is
compared with a phase-plane optimum computed there from raw.csv alone (no project code).
"""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest

from coordmotion import cli
from tests.first_principles import limits_of, optimum_of_raw, pace_use_of_program, read_csv, recheck
from tests.helpers import without_extra_files

pytestmark = pytest.mark.slow  # eight cells planned end to end (module fixture)

TABLE2_BRISK = """
name = "{name}"
sample_time = {dt}
distance_tolerance = {tol}

[frames]
b_in_a = [800.0, -600.0, 0.0]

[robots.A]
model = "zd130s"
task_frame = [1800.0, -200.0, 1100.0, 0.0]
start = [0.0, 0.0, 100.0, 0.0]
goal = [300.0, 500.0, 100.0, 0.0]
speed = 300.0
gain = 20.0
integral_time = 0.2
{limits_a}
[robots.B]
model = "zd130s"
task_frame = [2000.0, 400.0, 1100.0, 180.0]
start = [0.0, 0.0, 100.0, 0.0]
goal = [300.0, 1700.0, 100.0, 0.0]
speed = 500.0
gain = 20.0
integral_time = 0.2
{limits_b}
"""

SLOW_JOINTS = "velocity = [12.0, 12.0, 130.0, 40.0]\n"
JERK_1000 = "jerk = [1000.0, 1000.0, 1000.0, 1000.0]\n"
JERK_4000 = "jerk = [4000.0, 4000.0, 4000.0, 10000.0]\n"


def both(limits: str) -> tuple[str, str]:
    return "\n[robots.A.limits]\n" + limits, "\n[robots.B.limits]\n" + limits


#: name -> (sample time s, distance tolerance mm, robot A limits table, robot B limits table)
CELLS = {
    "brisk-1ms": (0.001, 5.0, "", ""),
    "brisk-4ms": (0.004, 5.0, "", ""),
    # 12 deg/s on JT1/JT2 and 40 deg/s on JT4: far under what the brisk motion asks (the raw
    # run turns B.JT4 by ~120 deg in ~3 s), so the velocity limits bind over much of the program
    "velocity-1ms": (0.001, 5.0, *both(SLOW_JOINTS)),
    "velocity-4ms": (0.004, 5.0, *both(SLOW_JOINTS)),
    "jerk4000-1ms": (0.001, 5.0, *both(JERK_4000)),
    "jerk4000-4ms": (0.004, 5.0, *both(JERK_4000)),
    "jerk1000-1ms": (0.001, 5.0, *both(JERK_1000)),
    # 1 um on the object: the rigid-length repair holds it at the samples, and the timed
    # program must keep it between them too (FK of the written joints), at 4 ms where the path
    # is also made dense (2 mm raw steps)
    "tight-4ms": (0.004, 0.001, "", ""),
}


class _Lazy(dict):
    """A dict that computes a missing entry on first use: a test needs only its own cells."""

    def __init__(self, compute):
        super().__init__()
        self._compute = compute

    def __missing__(self, name):
        self[name] = value = self._compute(name)
        return value


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """Each cell planned once for the module, on first use: name -> (cell path, out dir, report)."""
    root = tmp_path_factory.mktemp("cycle")

    def plan_one(name):
        dt, tol, lim_a, lim_b = CELLS[name]
        cell = root / f"{name}.toml"
        cell.write_text(TABLE2_BRISK.format(name=name, dt=dt, tol=tol, limits_a=lim_a, limits_b=lim_b))
        folder = root / name
        with without_extra_files():  # the tests here read the CSVs and the report only
            assert cli.main(["plan", str(cell), "--out", str(folder), "--quiet"]) == 0, name
        return cell, folder, json.loads((folder / "report.json").read_text())

    return _Lazy(plan_one)


def _optimum_inputs(cell_path, raw_csv) -> tuple:
    """Everything optimum_of_raw reads: raw.csv's bytes and each robot's velocity and
    acceleration limits and programmed speed (jerk limits are not among them: it is jerk-free)."""
    cell = tomllib.loads(cell_path.read_text())
    robots = tuple((tuple(limits_of(cell, n)["velocity"]), tuple(limits_of(cell, n)["acceleration"]),
                    cell["robots"][n]["speed"]) for n in "AB")
    return raw_csv.read_bytes(), robots


@pytest.fixture(scope="module")
def optimum(planned):
    """Independent phase-plane optimum (s) of each cell's raw path, jerk-free, v1.1 pace cap.

    Computed once per distinct input: a jerk cell whose raw.csv and velocity and acceleration
    limits are the brisk cell's of its period has, by construction, the same optimum, so it is
    the same call's result, not a second identical phase-plane pass."""
    by_inputs: dict = {}

    def compute(name):
        cell, folder, _ = planned[name]
        key = _optimum_inputs(cell, folder / "raw.csv")
        if key not in by_inputs:
            by_inputs[key] = optimum_of_raw(cell, folder / "raw.csv")
        return by_inputs[key]

    return _Lazy(compute)


@pytest.mark.parametrize("name", sorted(CELLS))
def test_every_program_meets_every_limit_from_its_csv(planned, name):
    cell, folder, report = planned[name]
    assert report["verdict"] == "go"
    assert recheck(cell, folder / "program.csv") == []


@pytest.mark.parametrize("name", sorted(set(CELLS) - {"tight-4ms"}))
def test_no_tcp_is_faster_than_its_pace_cap(planned, name):
    # the program's FK columns against max(programmed, raw speed there), placed on the raw path
    # by arc length; 1% for the sampling of the interpolated path (both sides are differences).
    # Not tight-4ms: its rigid-length repair moves the TCPs by up to 2 mm along their line, so
    # its path (and the raw-time speeds the cap is taken from) is no longer raw.csv's.
    _, folder, _ = planned[name]
    assert pace_use_of_program(planned[name][0], folder / "raw.csv", folder / "program.csv") <= 1.01


@pytest.mark.parametrize("name, allowed", [("brisk-1ms", 1.03), ("brisk-4ms", 1.05),
                                           ("velocity-1ms", 1.03), ("velocity-4ms", 1.05)])
def test_duration_is_near_the_independent_optimum(planned, optimum, name, allowed):
    _, folder, _ = planned[name]
    _, program = read_csv(folder / "program.csv")
    duration = program[-1, 0]
    # below the optimum only by the two discretisations' difference (finite differences on the
    # samples here, a C1 interpolant in the planner), never by a missing cap
    assert optimum[name] * 0.99 <= duration <= allowed * optimum[name], (duration, optimum[name])


def test_the_brisk_example_crosses_the_settling_tail_fast(planned):
    # raw run 14.3 s, of which the last ~10 s move both TCPs by under 0.5 mm
    _, folder, report = planned["brisk-1ms"]
    assert report["duration_s"] <= 3.9
    _, raw = read_csv(folder / "raw.csv")
    assert raw[-1, 0] > 3 * report["duration_s"]  # the tail really is most of the raw run


def test_velocity_limits_bind_and_the_report_says_so(planned, optimum):
    _, folder, report = planned["velocity-1ms"]
    assert optimum["velocity-1ms"] > 1.2 * optimum["brisk-1ms"]  # the limits really cost time
    kinds = {(b["kind"], b["robot"]) for b in report["final"]["binding"]}
    assert ("velocity", "A") in kinds or ("velocity", "B") in kinds, report["final"]["binding"]


@pytest.mark.parametrize("name", ["jerk4000-1ms", "jerk4000-4ms", "jerk1000-1ms"])
def test_jerk_limited_program_is_near_the_jerk_free_optimum(planned, optimum, name):
    _, folder, report = planned[name]
    _, program = read_csv(folder / "program.csv")
    assert program[-1, 0] <= 1.25 * optimum[name], (program[-1, 0], optimum[name])
    assert any(r["kind"] == "jerk" for r in report["repairs"])


def test_a_micrometre_tolerance_is_kept_between_the_samples(planned):
    cell, folder, report = planned["tight-4ms"]
    assert ("replan", "rigid-length") in {(r["kind"], r.get("method")) for r in report["repairs"]}
    assert recheck(cell, folder / "program.csv") == []  # FK of every written row within 1 um
    assert report["duration_s"] <= 1.05 * planned["brisk-4ms"][2]["duration_s"]


def test_binding_names_the_programmed_speed_of_the_brisk_cell(planned):
    from coordmotion.planner.report import binding_text

    _, folder, report = planned["brisk-1ms"]
    entries = report["final"]["binding"]
    assert entries[0]["kind"] == "pace"
    # independently: rows where a TCP (program.csv's FK columns) runs at >= 95% of its
    # programmed speed; the pace cap is max(programmed, raw), so it is active on at least those
    _, rows = read_csv(folder / "program.csv")
    speed_a = np.linalg.norm(np.diff(rows[:, 9:12], axis=0), axis=1) / 0.001
    speed_b = np.linalg.norm(np.diff(rows[:, 13:16], axis=0), axis=1) / 0.001
    at_programmed = np.mean((speed_a >= 0.95 * 300.0) | (speed_b >= 0.95 * 500.0))
    assert at_programmed > 0.5
    assert entries[0]["share"] >= at_programmed - 0.05
    assert binding_text(entries).startswith("cycle time set by programmed speed")


def test_binding_words_leave_out_entries_that_round_to_zero():
    from coordmotion.planner.report import binding_text

    entries = [{"robot": None, "joint": None, "kind": "pace", "share": 0.996},
               {"robot": "B", "joint": 4, "kind": "acceleration", "share": 0.004}]
    assert binding_text(entries) == "cycle time set by programmed speed (pace cap) 100%"
    entries[1]["share"] = 0.02
    assert binding_text(entries).endswith(", B JT4 acceleration 2%")
    # a program with no sample within 95 % of any limit still says so
    assert binding_text([{"robot": None, "joint": None, "kind": "none", "share": 1.0}]).endswith("100%")
