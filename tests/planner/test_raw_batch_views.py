"""run_batch where the two robots' views meet exactly: TCPs on one line with the axes, B's
heading at +-180 deg, and a generator whose views were made not to mirror each other.

The batch form computes the TCP-TCP line once and uses B's unit vector as A's negated; where a
component of the line is exactly zero, B's heading is atan2(+0.0, -x) = +180 deg in the online
step, which -vy would have turned into -180. The rows must still be the online step's, here
compared with the sign of every zero as well (np.signbit), not only by ==.
"""

from array import array

import numpy as np
import pytest

from coordmotion.planner.generator import CoordinatedGenerator, RobotMotion, run_batch


def online(gen: CoordinatedGenerator, steps: int) -> np.ndarray:
    rows = []
    while not gen.done and gen.k < steps:
        gen.step()
        rows.append((*gen.a, gen.gamma_a, *gen.b, gen.gamma_b, gen.dl))
    return np.array(rows)


def batch(gen: CoordinatedGenerator, steps: int) -> np.ndarray:
    rows = array("d")
    while not gen.done and gen.k < steps:
        assert not run_batch(gen, min(500, steps - gen.k), gen.l0, rows)
    return np.frombuffer(rows).reshape(-1, 9)


def same_bits(x: np.ndarray, y: np.ndarray) -> bool:
    return x.shape == y.shape and np.array_equal(x, y) and np.array_equal(np.signbit(x), np.signbit(y))


def motions(a0, b0, ga, gb, speeds=(100.0, 100.0)):
    return (RobotMotion(a0, 0.0, ga, speeds[0], 20.0, 0.2), RobotMotion(b0, 180.0, gb, speeds[1], 20.0, 0.2))


@pytest.mark.parametrize("pair", [
    # both on the x axis, moving along it: y and z of the line exactly 0, B's heading +180 deg
    ((0.0, 0.0, 0.0), (500.0, 0.0, 0.0), (300.0, 0.0, 0.0), (800.0, 0.0, 0.0)),
    # the same line, B's goal off the axis so the line turns through it
    ((0.0, 0.0, 100.0), (500.0, 0.0, 100.0), (0.0, 0.0, 100.0), (400.0, -200.0, 100.0)),
    # a line along y, A at -0.0 coordinates: signed zeros in the start
    ((-0.0, -0.0, -0.0), (-0.0, 700.0, -0.0), (-0.0, 300.0, -0.0), (-0.0, 1000.0, -0.0)),
])
def test_axis_aligned_lines_bit_for_bit(pair):
    m = motions(*pair, speeds=(100.0, 130.0))
    want = online(CoordinatedGenerator(*m, 0.004), 3000)
    got = batch(CoordinatedGenerator(*m, 0.004), 3000)
    assert len(want) > 100
    assert same_bits(got, want)


def test_views_that_do_not_mirror_take_the_online_step():
    m = motions((0.0, 0.0, 0.0), (500.0, 100.0, 0.0), (300.0, 200.0, 50.0), (800.0, 300.0, 50.0))
    ref, gen = CoordinatedGenerator(*m, 0.002), CoordinatedGenerator(*m, 0.002)
    for g in (ref, gen):  # B's last direction a little off A's negated: no mirror any more
        g.robot_b._u = (-0.9, -0.3, 0.1)
    want = online(ref, 400)
    got = batch(gen, 400)
    assert same_bits(got, want) and len(want) == 400
    assert gen.robot_b._u == ref.robot_b._u and gen.k == ref.k
