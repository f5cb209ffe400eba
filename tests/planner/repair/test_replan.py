"""planner.repair.replan: joint-range path repair (casadi/ipopt), checked by the numpy IK and FK.

The task path of every test is built here, not by the generator: robot A on its programmed
straight line from start to goal, the object's heading turned uniformly from its start to its
goal heading, B = A + l0 u(heading). On paper_table2 that keeps |B - A| = 1000 mm and both ends
on the cell's start and goal. Robot B's TCP then passes nearer its base mid-way than at either
end, so B's JT2 (lower arm from the vertical) dips mid-way: about -5.9 deg against +9.24 deg at
the start and +13.50 deg at the goal (numpy IK below). A cell whose B JT2 range starts at -4 deg
therefore has start and goal inside and the middle outside.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from coordmotion.limits.kinematics import IKStatus, fk, ik
from coordmotion.planner.cell import load_cell
from coordmotion.planner.frames import base2task, task2base
from coordmotion.planner.repair.replan import Replanned, replan_ranges
from tests.helpers import PAPER_CELL

CELL_FILE = PAPER_CELL
DEFAULT_MIN = [-180.0, -45.0, -100.0, -360.0]
DEFAULT_MAX = [180.0, 95.0, 30.0, 360.0]


@pytest.fixture(scope="module")
def cell():
    return load_cell(CELL_FILE)


def with_limits(cell, robot: str, position_min=None, position_max=None):
    """A copy of ``cell`` whose robot has other position limits (deg)."""
    r = cell.robots[robot]
    overrides = {}
    if position_min is not None:
        overrides["position_min"] = position_min
    if position_max is not None:
        overrides["position_max"] = position_max
    robots = dict(cell.robots)
    robots[robot] = dataclasses.replace(r, limits=r.limits.with_overrides(overrides))
    return dataclasses.replace(cell, robots=robots)


def straight_path(cell, n: int):
    """A straight from start to goal, heading turned uniformly, B rigidly 1000 mm ahead."""
    a_start, a_goal = cell.robots["A"].start[:3], cell.robots["A"].goal
    b_start = cell.robots["B"].start[:3] + cell.b_in_a
    b_goal = cell.robots["B"].goal + cell.b_in_a
    s = np.linspace(0.0, 1.0, n)[:, None]
    a = a_start + s * (a_goal - a_start)
    h0 = np.arctan2(*(b_start - a_start)[[1, 0]])
    h1 = np.arctan2(*(b_goal - a_goal)[[1, 0]])
    heading = h0 + s[:, 0] * (h1 - h0)
    b = a + 1000.0 * np.column_stack([np.cos(heading), np.sin(heading), np.zeros(n)])
    gamma = np.degrees(heading - h0)[:, None] + np.array([cell.robots["A"].start[3], cell.robots["B"].start[3]])
    return a, b, gamma


def joints_by_numpy(cell, a, b, gamma):
    """Joints (N, 8) deg and IK status (N, 2), with an FK round trip asserted on the way."""
    joints, status = [], []
    for i, (name, pos) in enumerate((("A", a), ("B", b - cell.b_in_a))):
        r = cell.robots[name]
        poses = np.column_stack([pos, gamma[:, i]])
        base = task2base(r.task_in_base, poses)
        q, s = ik(r.model.links, base)
        back = base2task(r.task_in_base, fk(r.model.links, q))
        np.testing.assert_allclose(back, poses, atol=1e-6)
        joints.append(q)
        status.append(s)
    return np.column_stack(joints), np.column_stack(status)


def test_the_hand_built_path_is_what_the_tests_assume(cell):
    a, b, gamma = straight_path(cell, 401)
    np.testing.assert_allclose(a[0], [0.0, 0.0, 100.0], atol=1e-9)
    np.testing.assert_allclose(b[0] - cell.b_in_a, [0.0, 0.0, 100.0], atol=1e-9)
    np.testing.assert_allclose(a[-1], [300.0, 500.0, 100.0], atol=1e-9)
    np.testing.assert_allclose(b[-1] - cell.b_in_a, [300.0, 1700.0, 100.0], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(b - a, axis=1), 1000.0, atol=1e-9)
    np.testing.assert_allclose(gamma[-1], [73.7398, 73.7398], atol=1e-4)  # 2 atan2(600, 800)
    joints, status = joints_by_numpy(cell, a, b, gamma)
    assert (status == IKStatus.OK).all()
    jt2_b = joints[:, 5]
    assert jt2_b[0] > -3.0 and jt2_b[-1] > -3.0  # start and goal 1 deg inside a -4 deg limit
    assert jt2_b.min() < -5.0 and 0 < jt2_b.argmin() < 400  # the middle 1 deg outside


def assert_repaired(cell, a, b, gamma, result: Replanned, margin: float):
    assert result.status == "ok", result.message
    n = a.shape[0]
    assert result.a_in_za.shape == (n, 3) and result.b_in_za.shape == (n, 3) and result.gamma.shape == (n, 2)
    for new, old in ((result.a_in_za, a), (result.b_in_za, b), (result.gamma, gamma)):
        np.testing.assert_allclose(new[[0, -1]], old[[0, -1]], rtol=0.0, atol=1e-9)
    length = np.linalg.norm(result.b_in_za - result.a_in_za, axis=1)
    np.testing.assert_allclose(length, 1000.0, rtol=0.0, atol=1e-6)
    # The orientation follows the object's line (the generator's rule), from the start's gammas.
    v = result.b_in_za - result.a_in_za
    heading = np.degrees(np.unwrap(np.arctan2(v[:, 1], v[:, 0])))
    np.testing.assert_allclose(result.gamma - gamma[0], np.repeat((heading - heading[0])[:, None], 2, axis=1), atol=1e-9)
    joints, status = joints_by_numpy(cell, result.a_in_za, result.b_in_za, result.gamma)
    assert (status == IKStatus.OK).all()
    low = np.concatenate([cell.robots[r].limits.position_min for r in "AB"])
    high = np.concatenate([cell.robots[r].limits.position_max for r in "AB"])
    assert (joints >= low).all() and (joints <= high).all()
    deviation = max(np.linalg.norm(result.a_in_za - a, axis=1).max(), np.linalg.norm(result.b_in_za - b, axis=1).max())
    assert result.max_deviation_mm == pytest.approx(deviation, abs=1e-6)
    assert f"{deviation:.1f} mm" in result.message
    assert result.solves >= 1 and result.iterations >= 1
    return joints, deviation


def test_bends_the_path_back_into_range(cell):
    narrow = with_limits(cell, "B", position_min=[-180.0, -4.0, -100.0, -360.0])
    a, b, gamma = straight_path(narrow, 2001)
    result = replan_ranges(narrow, a, b, gamma, margin_deg=1.0)
    joints, deviation = assert_repaired(narrow, a, b, gamma, result, 1.0)
    # The margin is kept (to BAND_SLACK_DEG) at the samples too, not only at the knots.
    assert joints[:, 5].min() >= -3.0 - 1e-2
    # It bends only as much as needed: a correction must exist, and it stays modest.
    assert 1.0 < deviation < 300.0


def test_a_wider_range_needs_a_smaller_bend(cell):
    deviations = []
    for low in (-3.0, -4.5):
        narrow = with_limits(cell, "B", position_min=[-180.0, low, -100.0, -360.0])
        a, b, gamma = straight_path(narrow, 801)
        result = replan_ranges(narrow, a, b, gamma)
        deviations.append(assert_repaired(narrow, a, b, gamma, result, 1.0)[1])
    assert deviations[1] < deviations[0]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_seeded_random_ranges_and_resolutions(cell, seed):
    rng = np.random.default_rng(seed)
    low = float(rng.uniform(-5.0, -2.5))
    n = int(rng.integers(200, 3000))
    knots = int(rng.integers(20, 50))
    margin = float(rng.uniform(0.2, 1.0))
    narrow = with_limits(cell, "B", position_min=[-180.0, low, -100.0, -360.0])
    a, b, gamma = straight_path(narrow, n)
    result = replan_ranges(narrow, a, b, gamma, margin_deg=margin, knots=knots)
    assert_repaired(narrow, a, b, gamma, result, margin)


def test_a_path_already_inside_is_kept(cell):
    a, b, gamma = straight_path(cell, 301)
    result = replan_ranges(cell, a, b, gamma)
    assert result.status == "ok" and result.solves == 0
    np.testing.assert_allclose(result.a_in_za, a, atol=1e-9)
    np.testing.assert_allclose(result.b_in_za, b, atol=1e-9)
    np.testing.assert_allclose(result.gamma, gamma, atol=1e-9)


def test_a_stretched_input_comes_back_rigid(cell):
    a, b, gamma = straight_path(cell, 301)
    stretch = 1.5 * np.sin(np.linspace(0.0, np.pi, 301))[:, None]  # mm, zero at both ends
    u = (b - a) / 1000.0
    result = replan_ranges(cell, a - stretch * u, b + stretch * u, gamma)
    assert result.status == "ok"
    np.testing.assert_allclose(np.linalg.norm(result.b_in_za - result.a_in_za, axis=1), 1000.0, atol=1e-6)
    np.testing.assert_allclose(result.a_in_za, a, atol=1e-9)  # half the stretch back on each side


@pytest.mark.parametrize("where, robot, limits", [
    # B's JT1 goes from 11.31 deg (atan2(400, 2000)) to -37.41 deg (its goal TCP at (1700, -1300)
    # in its base): a range from -30 deg excludes the goal itself.
    ("goal", "B", dict(position_min=[-30.0, -45.0, -100.0, -360.0])),
    # A's JT1 starts at -6.34 deg (TCP at (1800, -200) in its base): a range from -5 deg
    # excludes the start.
    ("start", "A", dict(position_min=[-5.0, -45.0, -100.0, -360.0])),
])
def test_a_range_that_excludes_an_end_is_infeasible(cell, where, robot, limits):
    bad = with_limits(cell, robot, **limits)
    a, b, gamma = straight_path(bad, 401)
    result = replan_ranges(bad, a, b, gamma)
    assert result.status == "infeasible"
    assert f"robot {robot} JT1" in result.message and where in result.message
    np.testing.assert_array_equal(result.a_in_za, a)
    np.testing.assert_array_equal(result.b_in_za, b)
    assert result.solves == 0


@pytest.mark.slow
def test_windows_too_narrow_for_any_path_do_not_raise(cell):
    # Every joint of both robots pinned to the straight path's own span, B's JT2 also cut off
    # below 9.0 deg (it starts at 9.24 and dips to -5.9): ipopt finds no path (locally). The contract: a status,
    # not an exception, and the input path handed back.
    tight = with_limits(cell, "A", position_min=[-6.4, -0.9, -28.42, 6.3], position_max=[8.2, 12.8, -27.0, 65.7])
    tight = with_limits(tight, "B", position_min=[-37.5, 9.0, -28.42, 168.6], position_max=[11.4, 13.6, -26.8, 291.2])
    # 51 samples, not 401: the same straight path and the same windows (B.JT2's dip below 9.0 deg
    # is seen at this resolution too), so ipopt still finds none, in a quarter of the time
    a, b, gamma = straight_path(tight, 51)
    result = replan_ranges(tight, a, b, gamma)
    assert result.status in ("infeasible", "failed")
    assert "ipopt" in result.message
    np.testing.assert_array_equal(result.a_in_za, a)


@pytest.mark.parametrize("shape_a, shape_b, shape_g", [((10, 2), (10, 3), (10, 2)), ((10, 3), (9, 3), (10, 2)),
                                                       ((10, 3), (10, 3), (10, 1)), ((0, 3), (0, 3), (0, 2))])
def test_bad_shapes_raise_value_error(cell, shape_a, shape_b, shape_g):
    # (a path of one or two samples is no longer a bad shape: a motionless cell has one, and its
    # re-plan is "infeasible" with the reason, tests/planner/repair/test_motionless_replan.py)
    with pytest.raises(ValueError, match="shape"):
        replan_ranges(cell, np.zeros(shape_a), np.ones(shape_b), np.zeros(shape_g))


def test_bad_options_raise_value_error(cell):
    a, b, gamma = straight_path(cell, 50)
    with pytest.raises(ValueError, match="knots"):
        replan_ranges(cell, a, b, gamma, knots=2)
    with pytest.raises(ValueError, match="margin_deg"):
        replan_ranges(cell, a, b, gamma, margin_deg=-1.0)
