"""Task frame <-> base frame, paper eqs. (1)-(4), by hand and by round trips."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coordmotion.planner.frames import base2task, task2base, task2base_scalar

PAPER_A = [1800.0, -200.0, 1100.0, 0.0]  # robot A's task frame in the paper cell


@pytest.mark.parametrize("frame, pose, expected", [
    # no rotation: a pure translation
    (PAPER_A, (0.0, 0.0, 100.0, 0.0), (1800.0, -200.0, 1200.0, 0.0)),
    (PAPER_A, (300.0, 500.0, 100.0, 36.87), (2100.0, 300.0, 1200.0, 36.87)),
    # turned 180 deg: x and y flip, gamma adds 180
    ([1800.0, -200.0, 1100.0, 180.0], (100.0, 50.0, 0.0, 10.0), (1700.0, -250.0, 1100.0, 190.0)),
    # turned 90 deg: (x, y) -> (-y, x)
    ([10.0, 20.0, -30.0, 90.0], (100.0, 50.0, 5.0, -20.0), (-40.0, 120.0, -25.0, 70.0)),
    # turned -30 deg: (x, y) = (2, 0) -> (sqrt 3, -1)
    ([0.0, 0.0, 0.0, -30.0], (2.0, 0.0, 0.0, 0.0), (math.sqrt(3.0), -1.0, 0.0, -30.0)),
])
def test_task2base_by_hand(frame, pose, expected):
    np.testing.assert_allclose(task2base(np.array(frame), np.array(pose)), expected, atol=1e-9)
    np.testing.assert_allclose(task2base_scalar(tuple(frame), *pose), expected, atol=1e-9)
    np.testing.assert_allclose(base2task(np.array(frame), np.array(expected)), pose, atol=1e-9)


def test_shapes_are_kept():
    rng = np.random.default_rng(3)
    poses = rng.normal(size=(5, 6, 4)) * 500
    frame = np.array([100.0, -50.0, 20.0, 33.0])
    out = task2base(frame, poses)
    assert out.shape == poses.shape
    for idx in np.ndindex(5, 6):
        np.testing.assert_allclose(out[idx], task2base_scalar(tuple(frame), *poses[idx]), atol=1e-9)


coord = st.floats(-5000.0, 5000.0)
angle = st.floats(-720.0, 720.0)


@settings(max_examples=300, deadline=None)
@given(st.tuples(coord, coord, coord, angle), st.tuples(coord, coord, coord, angle))
def test_base2task_inverts_task2base(frame, pose):
    base = task2base(np.array(frame), np.array(pose))
    np.testing.assert_allclose(base2task(np.array(frame), base), pose, atol=1e-7)
    np.testing.assert_allclose(task2base_scalar(frame, *pose), base, atol=1e-9)
    # a rotation about the vertical keeps horizontal distances from the frame origin
    assert math.hypot(base[0] - frame[0], base[1] - frame[1]) == pytest.approx(math.hypot(pose[0], pose[1]), abs=1e-7)


@settings(max_examples=100, deadline=None)
@given(st.tuples(coord, coord, coord, angle), st.lists(st.tuples(coord, coord, coord, angle), min_size=1, max_size=20))
def test_task2base_scalar_equals_vectorised(frame, poses):
    out = task2base(np.array(frame), np.array(poses))
    for row, pose in zip(out, poses):
        np.testing.assert_allclose(task2base_scalar(frame, *pose), row, atol=1e-9)
