"""Cycle time under the contract's v1.1 pace cap, on cells made here (not in the repository).

The paper's Table 2 layout at brisk programmed speeds (300 mm/s A, 500 mm/s B) with a 5 mm
distance tolerance: the corrector settles for seconds over fractions of a millimetre at the
end of the raw run, which the program must cross at what those millimetres cost at the limits.
Every program is re-checked from its CSV by tests/first_principles.py, and its duration is
compared with a phase-plane optimum computed there from raw.csv alone (no project code).
"""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest

from coordmotion import cli
from tests.first_principles import limits_of, optimum_of_raw, pace_use_of_program, read_csv, recheck
from tests.helpers import random_cell_text, without_extra_files

pytestmark = pytest.mark.slow  # seven cells and three random ones planned end to end (module fixtures)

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
    # (jerk 1000 deg/s^3 at 1 ms, a tuning cell of docs/jerk-timing.md, is a benchmark's now:
    # the random cells below carry a jerk-limited one)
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
    # raw run 14.3 s, of which the last ~10 s move both TCPs by under 0.5 mm: the program is
    # near the optimum (above), which crosses that tail in a fraction of its raw time
    _, folder, report = planned["brisk-1ms"]
    _, raw = read_csv(folder / "raw.csv")
    assert raw[-1, 0] > 3 * report["duration_s"]  # the tail really is most of the raw run


def test_velocity_limits_bind_and_the_report_says_so(planned, optimum):
    _, folder, report = planned["velocity-1ms"]
    assert optimum["velocity-1ms"] > 1.2 * optimum["brisk-1ms"]  # the limits really cost time
    kinds = {(b["kind"], b["robot"]) for b in report["final"]["binding"]}
    assert ("velocity", "A") in kinds or ("velocity", "B") in kinds, report["final"]["binding"]


@pytest.mark.parametrize("name", ["jerk4000-1ms", "jerk4000-4ms"])
def test_jerk_limited_program_is_within_a_loose_factor_of_its_lower_bound(planned, optimum, name):
    # the tight figures of these cells are benchmarks' (docs/jerk-timing.md), not asserts here
    cell, folder, report = planned[name]
    _, program = read_csv(folder / "program.csv")
    bound = jerk_lower_bound(cell, folder / "raw.csv", optimum[name])
    assert bound <= program[-1, 0] <= JERK_FACTOR * bound, (program[-1, 0], bound)
    assert any(r["kind"] == "jerk" for r in report["repairs"])


def test_a_micrometre_tolerance_is_kept_between_the_samples(planned):
    cell, folder, report = planned["tight-4ms"]
    assert ("replan", "rigid-length") in {(r["kind"], r.get("method")) for r in report["repairs"]}
    assert recheck(cell, folder / "program.csv") == []  # FK of every written row within 1 um
    assert report["duration_s"] <= 1.05 * planned["brisk-4ms"][2]["duration_s"]


def test_binding_names_the_programmed_speed_of_the_brisk_cell(planned):
    from coordmotion.planner.report import binding_text
    from coordmotion.planner.types import BindingEntry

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
    assert binding_text(tuple(BindingEntry(**e) for e in entries)).startswith("cycle time set by programmed speed")


def test_binding_words_leave_out_entries_that_round_to_zero():
    from coordmotion.planner.report import binding_text
    from coordmotion.planner.types import BindingEntry

    pace = BindingEntry(None, None, "pace", 0.996)
    assert binding_text((pace, BindingEntry("B", 4, "acceleration", 0.004))) == \
        "cycle time set by programmed speed (pace cap) 100%"
    assert binding_text((pace, BindingEntry("B", 4, "acceleration", 0.02))).endswith(", B JT4 acceleration 2%")
    # a program with no sample within 95 % of any limit still says so
    assert binding_text((BindingEntry(None, None, "none", 1.0),)).endswith("100%")


# --- seeded random cells: loose bounds no constant was tuned to ------------------------------

#: Jerk-free programs within this factor of the independent optimum (the evaluation's tight
#: figures: benchmarks/); jerk-limited ones within JERK_FACTOR of the rigorous lower bound.
JERK_FREE_FACTOR = 1.10
JERK_FACTOR = 2.0


def random_seed() -> int:
    """A seed nobody chose: the day's date (COORDMOTION_TEST_SEED overrides), in every message."""
    import datetime
    import os

    return int(os.environ.get("COORDMOTION_TEST_SEED", datetime.date.today().strftime("%Y%m%d")))


def brisk_random_cell(rng, name: str, jerk: bool) -> str:
    """A random valid cell (tests/helpers.random_cell_text) at 1, 2 or 4 ms made brisk: both
    programmed speeds x4 and a 5 mm tolerance; jerk 4000/4000/4000/10000 deg/s^3 or none; a raw
    run of at most 12 s (a longer one is a no-go, drawn again)."""
    cell = tomllib.loads(random_cell_text(rng))
    lines = [f'name = "{name}"', f"sample_time = {rng.choice([0.001, 0.002, 0.004])}",
             "distance_tolerance = 5.0", "max_duration = 12.0", "[frames]",   # short raw runs: cheap
             f"b_in_a = {list(cell['frames']['b_in_a'])}"]
    for robot in "AB":
        r = cell["robots"][robot]
        lines += [f"[robots.{robot}]", 'model = "zd130s"'] + [
            f"{key} = {r[key]!r}" for key in ("task_frame", "start", "goal", "gain", "integral_time")]
        lines.append(f"speed = {4 * r['speed']!r}")
        limits = {key: value for key, value in r.get("limits", {}).items() if key != "jerk"}
        if jerk:
            limits["jerk"] = [4000.0, 4000.0, 4000.0, 10000.0]
        if limits:
            lines.append(f"[robots.{robot}.limits]")
            lines += [f"{key} = {list(value)}" for key, value in limits.items()]
    return "\n".join(lines) + "\n"


def rest_to_rest_s(length: float, v: float, a: float, j: float) -> float:
    """Least time (s) of a 1-DoF rest-to-rest move of ``length`` under v, a, j, by hand: the
    symmetric double-S profile (Biagiotti and Melchiorri, Trajectory Planning for Automatic
    Machines and Robots, 3.4). Reaching a speed w from rest takes T(w) = w/a + a/j where
    w >= a^2/j, else 2 sqrt(w/j), over the distance w T(w)/2; with a cruise at w = v the time is
    L/v + T(v), else the two ramps meet at the w where w T(w) = L, and the time is 2 T(w)."""
    length = abs(length)
    ramp = lambda w: w / a + a / j if w >= a * a / j else 2.0 * math.sqrt(w / j)
    if v * ramp(v) <= length:
        return length / v + ramp(v)
    lo, hi = 0.0, v                            # w T(w) increases with w
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if mid * ramp(mid) <= length else (lo, mid)
    return 2.0 * ramp(lo)


def jerk_lower_bound(cell_path, raw_csv, jerk_free_optimum: float) -> float:
    """A rigorous lower bound (s) on any jerk-limited program along the raw path: the jerk-free
    optimum, and each joint's 1-D rest-to-rest minimum time for its net motion under its v/a/j."""
    cell = tomllib.loads(cell_path.read_text())
    _, raw = read_csv(raw_csv)
    net = raw[-1, 1:9] - raw[0, 1:9]
    times = [jerk_free_optimum]
    for i, robot in enumerate("AB"):
        lim = limits_of(cell, robot)
        if lim["jerk"] is None:
            continue
        for k in range(4):
            times.append(rest_to_rest_s(net[4 * i + k], lim["velocity"][k], lim["acceleration"][k],
                                        lim["jerk"][k]))
    return max(times)


def test_the_hand_rest_to_rest_time_is_ruckigs():
    import ruckig

    for length, v, a, j in [(50.0, 20.0, 40.0, 400.0), (0.01, 130.0, 400.0, 1000.0), (3.0, 130.0, 400.0, 4000.0)]:
        inp = ruckig.InputParameter(1)
        inp.current_position, inp.target_position = [0.0], [length]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
        traj = ruckig.Trajectory(1)
        ruckig.Ruckig(1).calculate(inp, traj)
        assert rest_to_rest_s(length, v, a, j) == pytest.approx(traj.duration, rel=1e-6)


@pytest.fixture(scope="module")
def random_planned(tmp_path_factory):
    """Two brisk jerk-free and one brisk jerk-limited random cell of the day's seed, planned;
    a no-go or a cell with nothing to move (a random cell may be either) is drawn again:
    (seed, [(cell, folder, report, jerk)])."""
    seed = random_seed()
    rng = np.random.default_rng(seed)
    root = tmp_path_factory.mktemp("random")
    out = []
    for i, jerk in enumerate([False, False, True]):
        for attempt in range(4):  # a few redraws where a cell is a no-go
            cell = root / f"r{i}-{attempt}.toml"
            cell.write_text(brisk_random_cell(rng, f"r{i}", jerk))
            folder = root / f"r{i}-{attempt}"
            with without_extra_files():
                code = cli.main(["plan", str(cell), "--out", str(folder), "--quiet"])
            assert code in (0, 1), (seed, i, code)
            if code == 0 and json.loads((folder / "report.json").read_text())["duration_s"] > 0:
                out.append((cell, folder, json.loads((folder / "report.json").read_text()), jerk))
                break
    return seed, out


def test_random_cells_meet_every_limit_and_their_bounds(random_planned):
    seed, cells = random_planned
    assert len(cells) >= 2, f"seed {seed}: too few go cells"
    for cell, folder, report, jerk in cells:
        assert recheck(cell, folder / "program.csv") == [], (seed, cell.name)
        optimum_s = optimum_of_raw(cell, folder / "raw.csv")
        duration = report["duration_s"]
        timing = [r for r in report["repairs"] if r["kind"] in ("retime", "jerk")]
        # the report's own optimum is the independent figure (the same path where it is raw.csv's)
        assert timing and timing[-1]["optimal_duration_s"] is not None, (seed, cell.name)
        if jerk:
            bound = jerk_lower_bound(cell, folder / "raw.csv", optimum_s)
            assert 0.99 * bound <= duration <= JERK_FACTOR * bound, (seed, cell.name, duration, bound)
        else:
            assert duration <= JERK_FREE_FACTOR * optimum_s, (seed, cell.name, duration, optimum_s)
