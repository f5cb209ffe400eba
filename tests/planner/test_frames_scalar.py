"""planner.frames.task2base_scalar_of, the online loop's task -> base map, against the vectorised
task2base and eqs. (1)-(4) by hand."""

import math

import numpy as np

from coordmotion.planner.frames import task2base, task2base_scalar_of


def test_bound_form_equals_the_vectorised_one_on_random_frames():
    rng = np.random.default_rng(1611)
    frames = np.column_stack([rng.uniform(-3000.0, 3000.0, (50, 3)), rng.uniform(-360.0, 360.0, 50)])
    poses = np.column_stack([rng.uniform(-2000.0, 2000.0, (200, 3)), rng.uniform(-180.0, 180.0, 200)])
    for frame in frames:
        to_base = task2base_scalar_of(tuple(frame))
        got = np.array([to_base(*pose) for pose in poses.tolist()])
        np.testing.assert_allclose(got, task2base(frame, poses), rtol=0.0, atol=1e-9)


def test_bound_form_by_hand():
    # a frame at (100, 200, 300) turned 90 deg: x of the task frame is y of the base frame
    to_base = task2base_scalar_of((100.0, 200.0, 300.0, 90.0))
    x, y, z, gamma = to_base(10.0, 0.0, 5.0, 30.0)
    assert math.isclose(x, 100.0, abs_tol=1e-12) and math.isclose(y, 210.0) and z == 305.0 and gamma == 120.0
