"""A cell whose goals are its starts has a one-sample path: where that sample breaks the
clearance, the repair says no-go with the reason (exit 1), never an exception (exit 3)."""

from __future__ import annotations

import json

import numpy as np

from coordmotion import cli
from coordmotion.planner.cell import load_cell
from coordmotion.planner.repair.replan import replan_clearance, replan_ranges
from coordmotion.planner.types import Status

# B's base 582 mm from A's: the arms overlap where they stand, and nothing moves
MOTIONLESS_OVERLAP = """\
name = "motionless"
sample_time = 0.001
max_duration = 5.0
[frames]
b_in_a = [-582.0, 71.6, 0.0]
[robots.A]
model = "zd130s"
task_frame = [2063.3, -103.8, 844.2, 30.0]
start = [0.0, 0.0, 112.1, -86.0]
goal = [0.0, 0.0, 112.1]
speed = 82.6
gain = 5.27
integral_time = 0.59
[robots.B]
model = "zd130s"
task_frame = [1361.3, -152.9, 989.2, 180.0]
start = [75.6, -183.7, 112.1, -37.7]
goal = [75.6, -183.7, 112.1]
speed = 135.6
gain = 24.0
integral_time = 0.147
"""


def test_a_motionless_cell_whose_arms_overlap_is_a_no_go_naming_both(tmp_path, capsys):
    cell = tmp_path / "motionless.toml"
    cell.write_text(MOTIONLESS_OVERLAP, encoding="utf-8")
    assert cli.main(["check", str(cell), "--json", "--quiet"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["verdict"] == "no-go"
    assert "robot A and robot B" in report["reasons"][0] and "at the start itself" in report["reasons"][0]
    assert any(v["kind"] == "clearance" and v["against"] == "B" for v in report["raw"]["violations"])


def test_the_re_plans_take_a_path_of_one_or_two_samples(tmp_path):
    path = tmp_path / "motionless.toml"
    path.write_text(MOTIONLESS_OVERLAP, encoding="utf-8")
    cell = load_cell(path)
    a = np.array([[0.0, 0.0, 112.1], [1.0, 0.0, 112.1]])
    b = a + [800.0, -600.0, 0.0]
    gamma = np.zeros((2, 2))
    for n in (1, 2):
        for replan in (replan_ranges, replan_clearance):
            result = replan(cell, a[:n], b[:n], gamma[:n])
            assert result.status == Status.INFEASIBLE, (n, replan.__name__, result.message)
            assert result.a_in_za.shape == (n, 3)
