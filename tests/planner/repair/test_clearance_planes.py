"""The clearance re-plan's pieces: the arm chain in casadi, arm-arm planes, the words of a violation."""

import numpy as np
import pytest

from coordmotion.limits.checks import Violation
from coordmotion.limits.geometry import NOMINAL_ZD130S, arm_segments, base2za_of
from coordmotion.limits.models import Links
from coordmotion.planner.repair.clearance import BODY_ENDS, arm_points, separation_of_hulls
from coordmotion.planner.report.reasons import clearance_pairs_text, violation_words

ca = pytest.importorskip("casadi")

LINKS = Links(l1=1250.0, l2=1450.0, l3=300.0, l4=940.0, l5=255.0, l6=300.0)


def test_the_casadi_chain_is_the_capsule_model():
    # the symbolic chain the re-plan constrains is the numpy model the checker measures
    rng = np.random.default_rng(16)
    joints = rng.uniform([-170.0, -40.0, -90.0, -300.0], [170.0, 90.0, 25.0, 300.0], (20, 4))
    m = base2za_of((1800.0, -200.0, 1100.0, 30.0), (800.0, -600.0, 0.0))
    q = ca.MX.sym("q", 20, 4)
    f = ca.Function("chain", [q], arm_points(ca, LINKS, q, m))
    points = [np.asarray(p) for p in f(joints)]
    want = arm_segments(LINKS, joints, m)  # (N, K, 2, 3)
    for body, (i, j) in enumerate(BODY_ENDS):
        np.testing.assert_allclose(points[i], want[:, body, 0], atol=1e-9)
        np.testing.assert_allclose(points[j], want[:, body, 1], atol=1e-9)


def _best_margin(body, radius, other, other_radius):
    opti = ca.Opti()
    normal, offset, margin = opti.variable(1, 3), opti.variable(), opti.variable()
    rows = lambda pts: [ca.DM(np.asarray(p, dtype=float).reshape(1, 3)) for p in pts]
    for g in separation_of_hulls(ca, rows(body), radius, rows(other), other_radius, normal, offset, margin):
        opti.subject_to(g >= 0)
    opti.set_initial(normal, np.array([[0.0, 0.0, -1.0]]))
    opti.minimize(-margin)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "tol": 1e-10})
    return float(opti.solve().value(margin))


def test_two_capsules_keep_their_distance_less_both_radii():
    # crossed at right angles, 30 mm apart vertically: 30 - 5 - 10 = 15 mm by hand
    got = _best_margin([(0.0, 0.0, 0.0), (100.0, 0.0, 0.0)], 5.0, [(50.0, -50.0, 30.0), (50.0, 50.0, 30.0)], 10.0)
    assert got == pytest.approx(15.0, abs=1e-5)
    # end to end along x: the gap between the ends, 40 mm, less the radii
    got = _best_margin([(0.0, 0.0, 0.0), (100.0, 0.0, 0.0)], 5.0, [(140.0, 0.0, 0.0), (240.0, 0.0, 0.0)], 10.0)
    assert got == pytest.approx(25.0, abs=1e-5)


def test_the_part_is_named_the_part_never_none():
    part = Violation(None, None, "clearance", 1.0, 20.0, 50.0, against="obstacle:crate")
    arms = Violation("A", None, "clearance", 0.0, -5.0, 50.0, against="B")
    assert violation_words(part) == "the part and obstacle 'crate' clearance"
    assert violation_words(Violation("B", 2, "position", 1.0, 99.0, 95.0)) == "B JT2 position"
    assert clearance_pairs_text([part, arms, part]) == "the part and obstacle 'crate', robot A and robot B"
    assert "None" not in violation_words(part) + clearance_pairs_text([part])
    assert NOMINAL_ZD130S.flange == 100.0  # the radius the end-to-end tests' cells override to
