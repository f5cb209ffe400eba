"""The smooth separation form of clearance: its best margin is the closed-form distance."""

import math

import numpy as np
import pytest

from coordmotion.limits.clearance import Obstacle, PartBox
from coordmotion.limits.distances import box_box, segment_box
from coordmotion.planner.repair.clearance import flange_vertices, part_vertices, separation

ca = pytest.importorskip("casadi")


def _best_margin(vertices_of, radius, obstacle):
    """max s such that a plane separates the body from the obstacle by s (ipopt)."""
    opti = ca.Opti()
    normal, offset, margin = opti.variable(1, 3), opti.variable(), opti.variable()
    for g in separation(ca, vertices_of(), radius, obstacle, normal, offset, margin):
        opti.subject_to(g >= 0)
    opti.set_initial(normal, np.array([[0.0, 0.0, 1.0]]))
    opti.minimize(-margin)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "tol": 1e-10})
    return float(opti.solve().value(margin))


OBSTACLE = Obstacle("pallet", [100.0, -300.0, -600.0], [900.0, 400.0, -50.0])


@pytest.mark.parametrize("a, b", [
    ((0.0, 0.0, 100.0), (1000.0, 0.0, 100.0)),  # level, along x, over the pallet: 50 - 0 = 150 - 100
    ((-200.0, -500.0, 150.0), (600.0, 100.0, 150.0)),  # level, turned
    ((0.0, 0.0, 100.0), (900.0, 300.0, 400.0)),  # tilted
])
def test_part_margin_is_the_box_distance(a, b):
    part = PartBox(300.0, 200.0)
    a, b = np.array(a), np.array(b)
    # the same part box, built independently: axes along, across (horizontal), third
    u = (b - a) / np.linalg.norm(b - a)
    w = np.cross([0.0, 0.0, 1.0], u)
    w /= np.linalg.norm(w)
    axes = np.stack([u, w, np.cross(u, w)])
    half = np.array([np.linalg.norm(b - a) / 2, 150.0, 100.0])
    want = float(box_box((a + b) / 2, axes, half, OBSTACLE.min_mm, OBSTACLE.max_mm))
    got = _best_margin(lambda: part_vertices(ca, ca.DM(a).T, ca.DM(b).T, part), 0.0, OBSTACLE)
    assert want > 0.0
    assert got == pytest.approx(want, rel=1e-6, abs=1e-5)


def test_part_margin_level_over_the_pallet_by_hand():
    # level part from x 0 to 1000 at TCP height 100: its underside at 0, the pallet's top at -50
    got = _best_margin(lambda: part_vertices(ca, ca.DM([[0.0, 0.0, 100.0]]), ca.DM([[1000.0, 0.0, 100.0]]),
                                             PartBox(300.0, 200.0)), 0.0, OBSTACLE)
    assert got == pytest.approx(50.0, abs=1e-5)


def test_flange_margin_is_the_capsule_distance():
    tcp = np.array([1000.0, 600.0, 20.0])
    want = float(segment_box(tcp, tcp + [0.0, 0.0, 300.0], OBSTACLE.min_mm, OBSTACLE.max_mm)) - 100.0
    got = _best_margin(lambda: flange_vertices(ca, ca.DM(tcp).T, 300.0), 100.0, OBSTACLE)
    # by hand: 100 beyond the x face, 200 beyond the y face, its foot 70 over the top, less r = 100
    assert want == pytest.approx(math.sqrt(100.0**2 + 200.0**2 + 70.0**2) - 100.0)
    assert got == pytest.approx(want, rel=1e-6, abs=1e-5)


def test_small_replan_lifts_the_part_over_a_post():
    # the part (1000 long, level, along x) slides along y at TCP height 100 over a post whose top
    # is at z = 60, 60 mm above its underside (z = 0); lift the path as little as possible (ends
    # fixed) so that every point keeps 50 mm: the points over the post must rise by 60 + 50
    post = Obstacle("post", [300.0, 400.0, -600.0], [700.0, 600.0, 60.0])
    part, clearance, count = PartBox(300.0, 200.0), 50.0, 11
    ys = np.linspace(0.0, 1000.0, count)
    opti = ca.Opti()
    lift = opti.variable(count)
    opti.subject_to(lift[0] == 0)
    opti.subject_to(lift[count - 1] == 0)
    for k, y in enumerate(ys):
        a = ca.horzcat(0.0, y, 100.0 + lift[k])
        b = ca.horzcat(1000.0, y, 100.0 + lift[k])
        normal, offset = opti.variable(1, 3), opti.variable()
        opti.set_initial(normal, np.array([[0.0, 0.0, 1.0]]))
        for g in separation(ca, part_vertices(ca, a, b, part), 0.0, post, normal, offset, clearance):
            opti.subject_to(g >= 0)
    opti.minimize(ca.sumsqr(lift))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "tol": 1e-10})
    lifted = np.asarray(opti.solve().value(lift)).ravel()
    # re-checked with the closed form, independent of the solver: every point keeps the clearance
    for y, dz in zip(ys, lifted):
        centre = np.array([500.0, y, 100.0 + dz])
        d = box_box(centre, np.eye(3), np.array([500.0, 150.0, 100.0]), post.min_mm, post.max_mm)
        assert d >= clearance - 1e-6
    # the points whose footprint is over the post (y within 150 of 400..600) rise by 110; the
    # others are 50 mm or more beside it (y = 200, 800: footprint edge 50 from the post) and stay
    over = (ys > 400.0 - 150.0) & (ys < 600.0 + 150.0)
    np.testing.assert_allclose(lifted[over], 110.0, atol=1e-5)
    np.testing.assert_allclose(lifted[~over], 0.0, atol=1e-5)
