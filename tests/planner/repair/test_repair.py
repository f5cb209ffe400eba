"""Repair stage: its geometric pieces by hand, and whole plans re-checked from first principles."""

from __future__ import annotations

import json

import numpy as np
import pytest

from coordmotion import cli
from coordmotion.limits.checks import PairLimits
from coordmotion.limits.models import ZD130S
from coordmotion.planner.repair.branches import choose_branches
from coordmotion.planner.repair.rigid import rigid_length
from tests.first_principles import optimum_of_raw, read_csv, recheck
from tests.helpers import ROOT, without_extra_files

CELLS = sorted((ROOT / "cells").glob("*.toml"))


def test_rigid_length_by_hand():
    # A at the origin, B 1010 mm away on +X, the object 1000 mm long: each moves 5 mm inward.
    a = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    b = np.array([[1010.0, 0.0, 0.0], [0.0, 990.0, 0.0]])
    a2, b2 = rigid_length(a, b, 1000.0)
    np.testing.assert_allclose(a2, [[5.0, 0.0, 0.0], [0.0, -5.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(b2, [[1005.0, 0.0, 0.0], [0.0, 995.0, 0.0]], atol=1e-12)


def test_rigid_length_keeps_midpoint_and_direction():
    rng = np.random.default_rng(7)
    a = rng.uniform(-500, 500, (200, 3))
    b = a + rng.normal(size=(200, 3)) * 400 + 800
    a2, b2 = rigid_length(a, b, 1234.5)
    np.testing.assert_allclose(np.linalg.norm(b2 - a2, axis=1), 1234.5, rtol=1e-12)
    np.testing.assert_allclose((a2 + b2) / 2, (a + b) / 2, atol=1e-9)
    u, u2 = b - a, b2 - a2
    cos = np.sum(u * u2, axis=1) / np.linalg.norm(u, axis=1) / np.linalg.norm(u2, axis=1)
    np.testing.assert_allclose(cos, 1.0, atol=1e-12)


def test_branch_brings_jt4_back_into_range():
    lim = ZD130S.default_limits
    limits = PairLimits.of(lim, lim)
    joints = np.zeros((5, 8))
    joints[:, 7] = np.linspace(370.0, 440.0, 5)  # B.JT4 beyond +360: the same pose 360 deg lower
    joints[:, 3] = np.linspace(-10.0, 10.0, 5)  # A.JT4 fine: untouched
    out, notes = choose_branches(joints, limits)
    np.testing.assert_allclose(out[:, 7], np.linspace(10.0, 80.0, 5))
    np.testing.assert_allclose(out[:, 3], joints[:, 3])
    assert len(notes) == 1 and "robot B JT4" in notes[0] and "-360" in notes[0]


def test_branch_leaves_a_column_that_no_turn_helps():
    lim = ZD130S.default_limits
    limits = PairLimits.of(lim, lim)
    joints = np.zeros((3, 8))
    joints[:, 0] = [-170.0, 0.0, 170.0]  # JT1 spans 340 deg: any whole turn makes it worse
    out, notes = choose_branches(joints, limits)
    np.testing.assert_array_equal(out, joints)
    assert notes == []


@pytest.mark.parametrize("cell_path", CELLS, ids=[p.stem for p in CELLS])
def test_bundled_cells_plan_to_a_program_that_meets_every_limit(cell_path, planned):
    status, out = planned(cell_path)  # the session's `cli.py plan` of the bundled cell
    assert status == 0, f"{cell_path.name} is not go"
    assert recheck(cell_path, out / "program.csv") == []


# Cells not in the repository, made from the paper cell: each exercises one repair.
PAPER = (ROOT / "cells" / "paper_table2.toml").read_text()
B_LIMITS = "\n[robots.B.limits]\n"
VARIANTS = {
    # B.JT1 turns from 11.31 deg (atan2(400, 2000)) to -37.41 deg (atan2(-1300, 1700)), 48.7 deg,
    # in the raw 23.3 s, 2.1 deg/s on average; at most 1.6 deg/s it needs at least
    # 48.7 / 1.6 = 30.4 s, more than the raw run: the limit binds on most of the path.
    # (1.6 deg/s, not a slower limit: the same binding limit with a program a third as long,
    # so a third of the rows to write and re-check.)
    "velocity-binds": PAPER + B_LIMITS + "velocity = [1.6, 130.0, 130.0, 300.0]\n",
    # gain 1 lets the distance drift by far more than 0.02 mm: the rigid-length re-plan must act.
    "tight-tolerance": PAPER.replace("distance_tolerance = 2.0", "distance_tolerance = 0.02")
                            .replace("gain = 20.0", "gain = 1.0"),
    # At 4 ms the corrector lets the distance drift 3.6 mm; a 5 mm tolerance keeps the raw path
    # (no rigid-length move), so the optimum of raw.csv's own path is the reference below.
    "period-4ms": PAPER.replace("sample_time = 0.001", "sample_time = 0.004")
                       .replace("distance_tolerance = 2.0", "distance_tolerance = 5.0"),
    "jerk-limits": PAPER + B_LIMITS + "jerk = [2000.0, 2000.0, 2000.0, 5000.0]\n",
    # B.JT2 runs from +9.24 deg at the start down to +1.16 deg near t = 3.19 s and up to +13.50 deg
    # at the goal: a +5 deg stop leaves start and goal inside and only the casadi re-plan can help.
    # At 4 ms, not 1 ms: the same path (those three angles agree to 0.001 deg) and the same
    # repairs in the same order (rigid-length, joint-range, retime), a quarter of the samples
    # for the re-plan, the re-timing and the re-check.
    "range-replan": PAPER.replace("sample_time = 0.001", "sample_time = 0.004")
                    + B_LIMITS + "position_min = [-180.0, 5.0, -100.0, -360.0]\n",
}


@pytest.fixture(scope="module")
def variant(tmp_path_factory):
    """name -> (exit status, cell file, output folder) of `cli.py plan` of that variant, run once
    for the module (the duration test below reads the same plan as the limit test)."""
    done = {}

    def plan_once(name: str):
        if name not in done:
            folder = tmp_path_factory.mktemp(name)
            cell = folder / f"{name}.toml"
            cell.write_text(VARIANTS[name])
            out = folder / "out"
            with without_extra_files():  # the tests here read the CSVs and the report only
                done[name] = (cli.main(["plan", str(cell), "--out", str(out), "--quiet"]), cell, out)
        return done[name]

    return plan_once


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_variant_cells_come_out_go_and_meet_every_limit(name, variant):
    status, cell, out = variant(name)
    assert status == 0
    assert recheck(cell, out / "program.csv") == []
    report = json.loads((out / "report.json").read_text())
    kinds = {(r["kind"], r.get("method")) for r in report["repairs"]}
    if name == "tight-tolerance":
        assert ("replan", "rigid-length") in kinds
        assert report["raw"]["max_distance_error_mm"] > 0.02
    if name == "jerk-limits":
        assert any(k == "jerk" for k, _ in kinds)
    if name == "range-replan":
        assert ("replan", "joint-range") in kinds
        assert any(v["kind"] == "position" and v["robot"] == "B" and v["joint"] == 2
                   for v in report["raw"]["violations"])


@pytest.mark.slow
@pytest.mark.parametrize("name,allowed", [("velocity-binds", 1.03), ("period-4ms", 1.05)])
def test_durations_are_near_the_time_optimal_schedule_of_the_raw_path(name, allowed, variant):
    """Within 3% (5% at 4 ms) of the phase-plane optimum of the raw joint path under the joint
    velocity and acceleration limits and the v1.1 pace cap, computed from raw.csv alone by
    tests/first_principles.py (it shares no code with the planner)."""
    status, cell, out = variant(name)
    assert status == 0
    _, raw = read_csv(out / "raw.csv")
    _, program = read_csv(out / "program.csv")
    optimum = optimum_of_raw(cell, out / "raw.csv")
    duration = program[-1, 0]
    # the two routes discretise differently (finite differences on the samples there, a C1
    # interpolant here): the program may come out a little under that optimum, never far
    assert 0.99 * optimum <= duration <= allowed * optimum, (duration, optimum)
    if name == "velocity-binds":  # the limit binds: no faster than B.JT1's 48.7 deg turn at 1.6 deg/s
        assert duration >= (raw[:, 5].max() - raw[:, 5].min()) / 1.6
