"""Station clearance: by hand on simple stations, against an unpruned reference, online = whole."""

import math

import numpy as np
import pytest

from coordmotion.limits.clearance import (ArmPlacement, ClearanceFinding, ClearanceStepper, Obstacle, PartBox, Station,
                              clearance_findings, station_distances)
from coordmotion.limits.distances import box_box, segment_box, segment_segment
from coordmotion.limits.geometry import NOMINAL_ZD130S, arm_segments, base2za_of
from coordmotion.limits.kinematics import ik
from coordmotion.limits.models import ZD130S
from coordmotion.limits.tolerances import CLEARANCE_EXACT_BAND_MM
from coordmotion.planner.frames import task2base

LINKS = ZD130S.links
DT = 0.001
FAR = np.eye(4)
FAR[:3, 3] = (20000.0, 20000.0, 0.0)  # a robot out of everyone's way


def _arm(base2za, geometry=NOMINAL_ZD130S):
    return ArmPlacement(LINKS, geometry, base2za)


def _facing(x_mm):
    """A base turned 180 deg about z at (x_mm, 0, 0): its JT1 = 0 points along -x of ZA."""
    m = np.diag([-1.0, -1.0, 1.0, 1.0])
    m[0, 3] = x_mm
    return m


def _rows(a, b, n=1):
    return np.tile(np.concatenate([a, b]).astype(float), (n, 1))


def test_obstacle_under_the_flange_by_hand():
    # A at zero joints: flange from (2005, 0, 2190) down to the TCP (2005, 0, 1890), radius 100
    table = Obstacle("table", [1900.0, -100.0, 1700.0], [2100.0, 100.0, 1810.0])
    station = Station(_arm(np.eye(4)), _arm(FAR), (table,), None, 50.0)
    result = clearance_findings(station, _rows([0, 0, 0, 0], [0, 0, 0, 0]), DT)
    assert station.pairs == (("A", "B"), ("A", "obstacle:table"), ("B", "obstacle:table"))
    # 1890 - 1810 = 80 from the TCP to the table top, less the flange's radius
    assert result.distance_mm[0, 1] == pytest.approx(80.0 - 100.0)
    assert result.findings == (ClearanceFinding("A", "obstacle:table", 0.0, pytest.approx(-20.0), 50.0),)
    # what is far is clipped at the horizon: a lower bound, never more than the truth
    assert result.distance_mm[0, 0] == result.distance_mm[0, 2] == 50.0 + CLEARANCE_EXACT_BAND_MM


def test_columns_side_by_side_by_hand():
    # two arms at zero joints, parallel, bases 900 mm apart along y: the columns (radius 400 each)
    # are the nearest bodies, 900 - 800 = 100; lower arms 900 - 300, upper arms 900 - 250
    beside = np.eye(4)
    beside[1, 3] = 900.0
    station = Station(_arm(np.eye(4)), _arm(beside), clearance_mm=150.0)
    result = clearance_findings(station, _rows([0, 0, 0, 0], [0, 0, 0, 0], 3), DT)
    np.testing.assert_allclose(result.distance_mm[:, 0], 100.0)
    assert result.findings == (ClearanceFinding("A", "B", 0.0, pytest.approx(100.0), 150.0),)


def test_part_over_a_post_by_hand():
    # TCPs at (2005, 0, 1890) and (3005, 0, 1890): a level part 1000 x 300 x 200 spanning
    # x 2005..3005, y -150..150, z 1790..1990; a post under its middle with its top at z 1750
    post = Obstacle("post", [2400.0, -50.0, 1000.0], [2600.0, 50.0, 1750.0])
    station = Station(_arm(np.eye(4)), _arm(_facing(5010.0)), (post,), PartBox(300.0, 200.0), 50.0)
    result = clearance_findings(station, _rows([0, 0, 0, 0], [0, 0, 0, 0]), DT)
    assert station.pairs[3] == (None, "obstacle:post")
    assert result.distance_mm[0, 3] == pytest.approx(40.0)
    # the flanges: 395 mm beside the post and 140 mm over its top, less radius 100 (or clipped)
    flange = math.hypot(395.0, 140.0) - 100.0
    assert result.distance_mm[0, 1] == pytest.approx(min(flange, station.horizon_mm))
    assert [f.robot for f in result.findings] == [None]
    # turned 90 deg about the vertical, the part still covers the post: the same 40 mm
    turned = Station(_arm(np.eye(4)), _arm(_facing(5010.0)), (post,), PartBox(300.0, 200.0), 50.0)
    assert clearance_findings(turned, _rows([0, 0, 0, 0], [0, 0, 0, 0]), DT).distance_mm[0, 3] == pytest.approx(40.0)


def test_first_time_and_peak_by_hand():
    # A turns JT1 from 0 to 30 deg toward a wall at y >= 1000: the wrist's outer end, at radius
    # 2005 and with radius 120, is nearest: distance max(0, 1000 - 2005 sin(JT1)) - 120, and at
    # 30 deg the wrist's end (y = 1002.5) is in the wall
    wall = Obstacle("wall", [0.0, 1000.0, 0.0], [3000.0, 1100.0, 3000.0])
    station = Station(_arm(np.eye(4)), _arm(FAR), (wall,), None, 50.0)
    n = 3001
    jt1 = np.linspace(0.0, 30.0, n)
    joints = np.zeros((n, 8))
    joints[:, 0] = jt1
    result = clearance_findings(station, joints, DT)
    by_hand = np.maximum(1000.0 - 2005.0 * np.sin(np.radians(jt1)), 0.0) - 120.0
    first = int(np.argmax(by_hand < 50.0))
    assert result.findings == (ClearanceFinding("A", "obstacle:wall", first * DT, pytest.approx(-120.0), 50.0),)
    near = by_hand < station.horizon_mm
    np.testing.assert_allclose(result.distance_mm[near, 1], by_hand[near], atol=1e-9)
    assert near.sum() < n  # the start is beyond the horizon, so the clipping was exercised too


def _reference(station: Station, joints: np.ndarray) -> np.ndarray:
    """Every body pair of every row by the closed forms, no broad phase; the part's frame built
    here; clipped at the horizon like the checker's output."""
    seg_a = arm_segments(LINKS, joints[:, :4], station.arm_a.base2za)
    seg_b = arm_segments(LINKS, joints[:, 4:], station.arm_b.base2za)
    r_a, r_b = station.arm_a.geometry.radii_mm, station.arm_b.geometry.radii_mm
    cols = [(segment_segment(seg_a[:, :, None, 0], seg_a[:, :, None, 1], seg_b[:, None, :, 0], seg_b[:, None, :, 1])
             - r_a[:, None] - r_b[None, :]).reshape(len(joints), -1).min(axis=1)]
    tcp_a, tcp_b = seg_a[:, -1, 1], seg_b[:, -1, 1]
    u = (tcp_b - tcp_a) / np.linalg.norm(tcp_b - tcp_a, axis=1, keepdims=True)
    w = np.cross([0.0, 0.0, 1.0], u)
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    axes = np.stack([u, w, np.cross(u, w)], axis=1)
    length = np.linalg.norm(tcp_b - tcp_a, axis=1)
    for ob in station.obstacles:
        for seg, r in ((seg_a, r_a), (seg_b, r_b)):
            cols.append((segment_box(seg[..., 0, :], seg[..., 1, :], ob.min_mm, ob.max_mm) - r).min(axis=1))
        if station.part is not None:
            half = np.column_stack([length / 2, np.full_like(length, station.part.width_mm / 2),
                                    np.full_like(length, station.part.height_mm / 2)])
            cols.append(box_box((tcp_a + tcp_b) / 2, axes, half, ob.min_mm, ob.max_mm))
    return np.minimum(np.column_stack(cols), station.horizon_mm)


TABLE2_A = base2za_of((1800.0, -200.0, 1100.0, 0.0))
TABLE2_B = base2za_of((2000.0, 400.0, 1100.0, 180.0), (800.0, -600.0, 0.0))
OBSTACLES = (Obstacle("pallet", [100.0, 200.0, -1100.0], [900.0, 1000.0, -60.0]),
             Obstacle("fence", [-1500.0, -1400.0, -1100.0], [2500.0, -1300.0, 900.0]),
             Obstacle("post", [350.0, -350.0, -1100.0], [450.0, -250.0, 400.0]))


@pytest.fixture(scope="module")
def wandering():
    """A random smooth program of both arms over their ranges: tilted parts, crossing arms."""
    rng = np.random.default_rng(1612)
    n = 1200
    t = np.linspace(0.0, 1.0, n)[:, None]
    lo = np.tile([-180.0, -45.0, -100.0, -360.0], 2)
    hi = np.tile([180.0, 95.0, 30.0, 360.0], 2)
    a, b, c = (rng.uniform(lo, hi) for _ in range(3))
    return np.clip(a + (b - a) * t + (c - a) * np.sin(3.0 * math.pi * t) * 0.3, lo, hi)


@pytest.fixture(scope="module")
def level():
    """The Table 2 straight TCP lines at z = 100 (ZA) through the IK: a level part, near the pallet."""
    n = 1500
    t = np.linspace(0.0, 1.0, n)[:, None]
    tcp_a = np.array([0.0, 0.0, 100.0, 0.0]) + t * np.array([300.0, 500.0, 0.0, 0.0])
    tcp_b = np.array([0.0, 0.0, 100.0, 0.0]) + t * np.array([300.0, 1700.0, 0.0, 0.0])  # in ZB
    q_a, _ = ik(LINKS, task2base(np.array([1800.0, -200.0, 1100.0, 0.0]), tcp_a))
    q_b, _ = ik(LINKS, task2base(np.array([2000.0, 400.0, 1100.0, 180.0]), tcp_b))
    return np.column_stack([q_a, q_b])


@pytest.mark.parametrize("program", ["wandering", "level"])
def test_distances_match_the_unpruned_reference(program, request):
    joints = request.getfixturevalue(program)
    station = Station(_arm(TABLE2_A), _arm(TABLE2_B), OBSTACLES, PartBox(300.0, 200.0), 50.0)
    got = station_distances(station, joints)
    want = _reference(station, joints)
    np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-9)
    # both the exact and the clipped branch, and some breaches, were exercised
    assert (got < station.clearance_mm).any() and (got == station.horizon_mm).any()
    assert ((got > station.clearance_mm) & (got < station.horizon_mm)).any()


@pytest.mark.parametrize("program", ["wandering", "level"])
def test_online_form_gives_the_whole_program_numbers(program, request):
    joints = request.getfixturevalue(program)[::5]  # every 5th row: the online form is one numpy pass a row
    station = Station(_arm(TABLE2_A), _arm(TABLE2_B), OBSTACLES, PartBox(300.0, 200.0), 50.0)
    whole = clearance_findings(station, joints, DT)
    stepper = ClearanceStepper(station, DT)
    first_seen = {}
    for k, row in enumerate(joints):
        ok = stepper.push(row)
        assert ok == (whole.distance_mm[k] >= station.clearance_mm).all()
        for pair in stepper.new:
            first_seen[pair] = k * DT
    online = stepper.finish()
    assert np.array_equal(online.distance_mm, whole.distance_mm)
    assert online.findings == whole.findings and len(whole.findings) > 0
    assert first_seen == {(f.robot, f.against): f.t_first for f in whole.findings}


def test_far_obstacle_changes_nothing(level):
    near = Station(_arm(TABLE2_A), _arm(TABLE2_B), OBSTACLES[:1], PartBox(300.0, 200.0), 50.0)
    far = Obstacle("far", [50000.0, 50000.0, 0.0], [51000.0, 51000.0, 100.0])
    both = Station(_arm(TABLE2_A), _arm(TABLE2_B), OBSTACLES[:1] + (far,), PartBox(300.0, 200.0), 50.0)
    r1, r2 = clearance_findings(near, level, DT), clearance_findings(both, level, DT)
    assert r1.findings == r2.findings
    assert np.array_equal(r2.distance_mm[:, :4], r1.distance_mm)
    assert np.all(r2.distance_mm[:, 4:] == both.horizon_mm)


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="min < max"):
        Obstacle("flat", [0.0, 0.0, 0.0], [1.0, 1.0, 0.0])
    with pytest.raises(ValueError, match="3 values"):
        Obstacle("short", [0.0, 0.0], [1.0, 1.0])
    station = Station(_arm(np.eye(4)), _arm(FAR))
    with pytest.raises(ValueError, match=r"\(N, 8\)"):
        station_distances(station, np.zeros((3, 4)))
