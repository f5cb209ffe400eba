"""limits.binding: which limit sets the pace, by hand on programs whose uses are known."""

import numpy as np
import pytest

from coordmotion.limits.binding import binding, joint_uses
from coordmotion.limits.checks import PairLimits
from coordmotion.limits.models import ZD130S


def test_shares_by_hand():
    # 10 samples: A.JT1 velocity at 99% on 4, the pace cap at 100% on 3, nothing within 95% on 3
    uses = {("A", 1, "velocity"): np.array([0.99] * 4 + [0.5] * 6),
            (None, None, "pace"): np.array([0.2] * 4 + [1.0] * 3 + [0.94] * 3)}
    assert binding(uses) == [
        {"robot": "A", "joint": 1, "kind": "velocity", "share": 0.4},
        {"robot": None, "joint": None, "kind": "none", "share": 0.3},
        {"robot": None, "joint": None, "kind": "pace", "share": 0.3},
    ]


def test_the_highest_use_wins_a_sample():
    uses = {("B", 2, "acceleration"): np.array([0.96, 1.0]), ("B", 2, "velocity"): np.array([0.97, 0.96])}
    assert binding(uses) == [{"robot": "B", "joint": 2, "kind": "acceleration", "share": 0.5},
                             {"robot": "B", "joint": 2, "kind": "velocity", "share": 0.5}]


def test_joint_uses_from_a_ramp():
    # A.JT1 moves 0.13 deg per 1 ms row: 130 deg/s, 100% of the default 130 deg/s velocity limit
    lim = ZD130S.default_limits
    limits = PairLimits.of(lim, lim)
    rows = np.zeros((6, 8))
    rows[:, 0] = 0.13 * np.arange(6)
    uses = joint_uses(rows, limits, 0.001)
    np.testing.assert_allclose(uses[("A", 1, "velocity")][1:], 1.0)
    assert ("A", 1, "jerk") not in uses  # no jerk limit set: not a candidate
    assert uses[("A", 1, "acceleration")][1] == pytest.approx(130.0 / 0.001 / 400.0)
