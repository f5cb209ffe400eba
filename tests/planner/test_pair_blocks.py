"""The pair's FK and IK written in blocks and in place give the numbers of the one-array forms.

program_of_joints and distance_change_of_joints run FK in blocks of rows; joints_and_status
writes each robot's IK into its columns (ik's ``out``). The references are the same formulas
over the whole array at once, written here (limits.kinematics.fk and planner.frames.base2task on
every row, np.linalg.norm of the TCP-TCP vector): the same float operations, so the same bits.
"""

import numpy as np
import pytest

import coordmotion.planner.pair as pair
from coordmotion.limits.kinematics import fk, ik
from coordmotion.planner.cell import load_cell
from coordmotion.planner.frames import base2task, task2base
from tests.helpers import PAPER_CELL


@pytest.fixture(scope="module")
def cell():
    return load_cell(PAPER_CELL)


@pytest.fixture(scope="module")
def joints():
    """A smooth joint program of both robots, longer than two FK blocks."""
    n = 2 * pair.FK_BLOCK_ROWS + 123
    t = np.linspace(0.0, 1.0, n)[:, None]
    return np.tile([-60.0, 10.0, -20.0, 30.0], 2) + np.tile([120.0, 40.0, 30.0, -90.0], 2) * np.sin(2.0 * t + np.arange(8))


def test_program_of_joints_is_the_whole_array_fk(cell, joints):
    prog = pair.program_of_joints(cell, joints)
    a = base2task(cell.robots["A"].task_in_base, fk(cell.robots["A"].model.links, joints[:, :4]))
    b = base2task(cell.robots["B"].task_in_base, fk(cell.robots["B"].model.links, joints[:, 4:]))
    np.testing.assert_array_equal(prog.tcp, np.column_stack([a, b]))
    change = np.linalg.norm(b[:, :3] + cell.b_in_a - a[:, :3], axis=1) - cell.initial_distance_mm
    np.testing.assert_array_equal(prog.distance_change, change)
    np.testing.assert_array_equal(pair.distance_change_of_joints(cell, joints), change)
    assert prog.joints is joints
    assert np.ptp(change) > 1.0  # the arms move apart and together: the comparison is not of zeros


def test_joints_and_status_in_place_is_ik_of_each_robot(cell, joints):
    tcp = pair.program_of_joints(cell, joints).tcp
    tcp[100, :3] = (1e5, 0.0, 0.0)  # one pose of A out of reach: the status column is written too
    q, status = pair.joints_and_status(cell, tcp)
    for i, name in enumerate("AB"):
        r = cell.robots[name]
        want_q, want_status = ik(r.model.links, task2base(r.task_in_base, tcp[:, 4 * i:4 * i + 4]))
        np.testing.assert_array_equal(q[:, 4 * i:4 * i + 4], want_q)
        np.testing.assert_array_equal(status[:, i], want_status)
    assert status.dtype == np.int8 and status[100, 0] != 0 and not status[:100].any()
    np.testing.assert_allclose(q[:100], joints[:100], atol=1e-9)  # IK of FK is the joints back


def test_ik_out_refuses_wrong_shapes(cell):
    links = cell.robots["A"].model.links
    poses = np.zeros((5, 4)) + (1500.0, 0.0, 1000.0, 0.0)
    with pytest.raises(ValueError, match="out shapes"):
        ik(links, poses, out=(np.empty((4, 4)), np.empty(5, dtype=np.int8)))
    q, st = np.full((5, 4), np.nan), np.full(5, 7, dtype=np.int8)
    got_q, got_st = ik(links, poses, out=(q, st))
    assert got_q is q and got_st is st and not st.any() and np.isfinite(q).all()
