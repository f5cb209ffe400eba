"""ZD130S FK / IK (spec "Robot model zd130s", paper eqs. 5-10).

Expected poses are worked out by hand from the spec's FK with the links of Table 1
(l1 = 1250, l2 = 1450, l3 = 300, l4 = 940, l5 = 255, l6 = 300 mm); the IK is checked by FK of its
answer and against those hand poses; the vectorised form against a loop over the scalar one.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coordmotion.limits.kinematics import IKStatus, fk, fk_scalar, ik, ik_scalar
from coordmotion.limits.models import ZD130S

LINKS = ZD130S.links
L1, L2, L3, L4, L5, L6 = 1250.0, 1450.0, 300.0, 940.0, 255.0, 300.0
R2, R3 = math.sqrt(2.0), math.sqrt(3.0)

# (joints deg, pose mm/deg) by hand:
#   r = l3 + l1 sin(JT2) + l2 cos(JT3) + l5,  z = l4 + l1 cos(JT2) + l2 sin(JT3) - l6
HAND = [
    # all zero: r = 300 + 1450 + 255, z = 940 + 1250 - 300
    ((0.0, 0.0, 0.0, 0.0), (2005.0, 0.0, 1890.0, 0.0)),
    # JT2 = 90: lower arm horizontal, r = l3 + l1 + l2 + l5, z = l4 - l6 (arm stretched, d = l1 + l2)
    ((0.0, 90.0, 0.0, 0.0), (3255.0, 0.0, 640.0, 0.0)),
    # JT1 = 90: x goes to y, gamma = JT1 + JT4
    ((90.0, 0.0, 0.0, 0.0), (0.0, 2005.0, 1890.0, 90.0)),
    # JT2 = 30, JT3 = -60: r = 555 + 625 + 725, z = 640 + (1250 - 1450) sqrt(3)/2
    ((0.0, 30.0, -60.0, 0.0), (1905.0, 0.0, 640.0 - 100.0 * R3, 0.0)),
    # JT2 = 60, JT3 = -30, JT4 = 15: r = 555 + (625 + 725) sqrt(3), z = 940 + 625 - 725 - 300
    ((0.0, 60.0, -30.0, 15.0), (555.0 + 1350.0 * R3, 0.0, 540.0, 15.0)),
    # JT1 = -135, JT2 = 45, JT4 = 20: r = 2005 + 625 sqrt(2), x = y = -r / sqrt(2), z = 640 + 625 sqrt(2)
    ((-135.0, 45.0, 0.0, 20.0),
     (-(2005.0 + 625.0 * R2) / R2, -(2005.0 + 625.0 * R2) / R2, 640.0 + 625.0 * R2, -115.0)),
    # JT1 = 30, JT2 = -30, JT3 = 20, JT4 = -50: r = 555 - 625 + 1450 cos 20, z = 640 + 625 sqrt(3) + 1450 sin 20
    ((30.0, -30.0, 20.0, -50.0),
     ((-70.0 + 1450.0 * math.cos(math.radians(20))) * R3 / 2,
      (-70.0 + 1450.0 * math.cos(math.radians(20))) / 2,
      640.0 + 625.0 * R3 + 1450.0 * math.sin(math.radians(20)), -20.0)),
]


def spec_fk(q):
    """The spec's FK written out again (not the code's): joints deg -> (x, y, z, gamma)."""
    a1, a2, a3 = (math.radians(v) for v in q[:3])
    r = L3 + L1 * math.sin(a2) + L2 * math.cos(a3) + L5
    return (r * math.cos(a1), r * math.sin(a1), L4 + L1 * math.cos(a2) + L2 * math.sin(a3) - L6, q[0] + q[3])


def elbow_up(q) -> bool:
    """Elbow above the shoulder-wrist line in the arm plane (cross product of wrist and elbow > 0)."""
    a2, a3 = math.radians(q[1]), math.radians(q[2])
    er, ez = L1 * math.sin(a2), L1 * math.cos(a2)
    wr, wz = er + L2 * math.cos(a3), ez + L2 * math.sin(a3)
    return wr * ez - wz * er > 0.0


@pytest.mark.parametrize("joints, pose", HAND)
def test_fk_at_hand_computed_configurations(joints, pose):
    np.testing.assert_allclose(fk(LINKS, np.array(joints)), pose, atol=1e-9)
    np.testing.assert_allclose(fk_scalar(LINKS, *joints), pose, atol=1e-9)


def test_fk_vectorised_over_leading_axes():
    joints = np.array([[j for j, _ in HAND]] * 3)  # (3, 7, 4)
    out = fk(LINKS, joints)
    assert out.shape == joints.shape
    np.testing.assert_allclose(out, np.broadcast_to([p for _, p in HAND], out.shape), atol=1e-9)


@pytest.mark.parametrize("joints, pose", HAND)
def test_ik_of_hand_poses_returns_the_joints(joints, pose):
    q, status = ik(LINKS, np.array(pose))
    assert status == IKStatus.OK
    np.testing.assert_allclose(q, joints, atol=1e-7)
    *qs, s = ik_scalar(LINKS, *pose, 0.0)
    assert s == IKStatus.OK
    np.testing.assert_allclose(qs, joints, atol=1e-7)


# Elbow up <=> -90 < JT2 + JT3 < 90 (the upper arm turned clockwise from the lower arm);
# keep away from the stretched / folded boundary and from the JT1 axis.
def _elbow_up_joints():
    return st.tuples(
        st.floats(-179.0, 179.0), st.floats(-40.0, 90.0), st.floats(-95.0, 25.0), st.floats(-300.0, 300.0)
    ).filter(lambda q: -85.0 < q[1] + q[2] < 85.0
             and L3 + L5 + L1 * math.sin(math.radians(q[1])) + L2 * math.cos(math.radians(q[2])) > 20.0)


@settings(max_examples=300, deadline=None)
@given(_elbow_up_joints())
def test_ik_inverts_fk_on_elbow_up_joints(q):
    pose = spec_fk(q)
    joints, status = ik(LINKS, np.array(pose), jt1_seed_deg=q[0])
    assert status == IKStatus.OK
    np.testing.assert_allclose(joints, q, atol=1e-6)
    *qs, s = ik_scalar(LINKS, *pose, q[0])
    assert s == IKStatus.OK
    np.testing.assert_allclose(qs, q, atol=1e-6)
    np.testing.assert_allclose(spec_fk(qs), pose, atol=1e-6)


@settings(max_examples=300, deadline=None)
@given(
    st.floats(-180.0, 180.0),  # azimuth of the TCP, deg
    st.floats(210.0, 2690.0),  # shoulder-wrist distance d, strictly inside (|l1 - l2|, l1 + l2)
    st.floats(-80.0, 80.0),  # elevation of the wrist seen from the shoulder, deg
    st.floats(-400.0, 400.0),  # gamma, deg
)
def test_fk_of_ik_is_the_pose_in_the_reachable_annulus(azimuth, d, elevation, gamma):
    wr, wz = d * math.cos(math.radians(elevation)), d * math.sin(math.radians(elevation))
    radius = wr + L3 + L5
    if radius < 20.0:
        return  # near the JT1 axis: see the singular tests
    pose = (radius * math.cos(math.radians(azimuth)), radius * math.sin(math.radians(azimuth)),
            wz + L4 - L6, gamma)
    q, status = ik(LINKS, np.array(pose))
    assert status == IKStatus.OK
    p = spec_fk(q)
    np.testing.assert_allclose(p[:3], pose[:3], atol=1e-6)
    assert p[3] == pytest.approx(gamma, abs=1e-9)
    assert elbow_up(q)
    *qs, s = ik_scalar(LINKS, *pose, 0.0)
    assert s == IKStatus.OK
    np.testing.assert_allclose(qs, q, atol=1e-9)


def _random_poses(rng, shape):
    """Poses over and beyond the workspace, with some rows on the JT1 axis (singular)."""
    radius = rng.uniform(0.0, 4200.0, shape)
    az = rng.uniform(-np.pi, np.pi, shape)
    poses = np.stack([radius * np.cos(az), radius * np.sin(az), rng.uniform(-2500, 3500, shape),
                      rng.uniform(-720, 720, shape)], axis=-1)
    poses[rng.random(shape) < 0.1, :2] = 0.0
    return poses


def _scalar_along_axis0(poses, seed):
    """ik_scalar stepped along axis 0 (a trajectory per trailing index), JT1 from the row before."""
    flat = poses.reshape(poses.shape[0], -1, 4)
    joints = np.empty(flat.shape)
    status = np.empty(flat.shape[:2], dtype=int)
    for m in range(flat.shape[1]):
        prev = seed
        for n in range(flat.shape[0]):
            *q, s = ik_scalar(LINKS, *flat[n, m], prev)
            joints[n, m], status[n, m] = q, s
            prev = q[0]
    return joints.reshape(poses.shape), status.reshape(poses.shape[:-1])


@pytest.mark.parametrize("shape", [(200,), (60, 5), (30, 3, 2)])
@pytest.mark.parametrize("seed", [0.0, 400.0, -170.0])
def test_vectorised_ik_matches_scalar_along_axis0(shape, seed):
    rng = np.random.default_rng([len(shape), int(seed) % 1000, shape[0]])
    poses = _random_poses(rng, shape)
    joints, status = ik(LINKS, poses, jt1_seed_deg=seed)
    assert joints.shape == poses.shape and status.shape == shape
    ref_joints, ref_status = _scalar_along_axis0(poses, seed)
    np.testing.assert_array_equal(status, ref_status)
    np.testing.assert_allclose(joints, ref_joints, atol=1e-7)
    assert np.isfinite(joints).all()
    # the singular rows keep the previous JT1 (or the seed)
    assert {IKStatus.OK, IKStatus.SINGULAR, IKStatus.TOO_FAR}.issubset(set(status.ravel().tolist()))


def test_jt1_continuous_around_the_base_more_than_once():
    # the TCP circles the base 2.5 times at r = 2000, z = 1200; gamma turns with it
    turn = np.linspace(0.0, 900.0, 1801)  # deg
    poses = np.stack([2000 * np.cos(np.radians(turn)), 2000 * np.sin(np.radians(turn)),
                      np.full_like(turn, 1200.0), turn + 30.0], axis=-1)
    joints, status = ik(LINKS, poses)
    assert (status == IKStatus.OK).all()
    np.testing.assert_allclose(joints[:, 0], turn, atol=1e-9)  # unwrapped, no 360 jumps
    np.testing.assert_allclose(joints[:, 3], 30.0, atol=1e-9)  # JT4 = gamma - JT1
    prev, jt1 = 0.0, []
    for p in poses:
        q1, *_ = ik_scalar(LINKS, *p, prev)
        jt1.append(q1)
        prev = q1
    np.testing.assert_allclose(jt1, turn, atol=1e-9)
    # a seed one turn up puts the whole trajectory one turn up
    joints_up, _ = ik(LINKS, poses, jt1_seed_deg=350.0)
    np.testing.assert_allclose(joints_up[:, 0], turn + 360.0, atol=1e-9)


def test_jt1_branch_nearest_the_seed():
    pose = (2005.0 * math.cos(math.radians(170)), 2005.0 * math.sin(math.radians(170)), 1890.0, 0.0)
    q, _ = ik(LINKS, np.array(pose), jt1_seed_deg=-170.0)
    assert q[0] == pytest.approx(-190.0)
    assert q[3] == pytest.approx(190.0)
    assert ik_scalar(LINKS, *pose, -170.0)[0] == pytest.approx(-190.0)
    assert ik_scalar(LINKS, *pose, 0.0)[0] == pytest.approx(170.0)


# wrist target (d from the shoulder in the arm plane) -> pose along +X of the base
def _pose_of_wrist(wr, wz, gamma=0.0):
    return (wr + L3 + L5, 0.0, wz + L4 - L6, gamma)


@pytest.mark.parametrize("pose, expected", [
    (_pose_of_wrist(3000.0, 500.0), IKStatus.TOO_FAR),  # d = 3041 > l1 + l2 = 2700
    (_pose_of_wrist(2700.0, 1.0), IKStatus.TOO_FAR),  # just beyond the stretched arm
    (_pose_of_wrist(100.0, 50.0), IKStatus.TOO_NEAR),  # d = 112 < |l1 - l2| = 200
    (_pose_of_wrist(0.0, 0.0), IKStatus.TOO_NEAR),  # wrist on the shoulder, d = 0
    ((0.0, 0.0, 1000.0, 10.0), IKStatus.SINGULAR),  # TCP on the JT1 axis
    ((0.3, -0.4, 1000.0, 10.0), IKStatus.SINGULAR),  # 0.5 mm from it
])
def test_unreachable_and_singular_status_and_finite_joints(pose, expected):
    q, status = ik(LINKS, np.array(pose), jt1_seed_deg=25.0)
    assert status == expected
    assert np.isfinite(q).all()
    *qs, s = ik_scalar(LINKS, *pose, 25.0)
    assert s == expected
    assert np.isfinite(qs).all()
    np.testing.assert_allclose(qs, q, atol=1e-9)
    if expected == IKStatus.SINGULAR:
        assert q[0] == pytest.approx(25.0)  # JT1 kept from the seed / previous step
        assert q[3] == pytest.approx(pose[3] - 25.0)
    # in a trajectory too (vectorised): rows after a regular one keep its JT1
    traj = np.array([(2005.0 * math.cos(0.5), 2005.0 * math.sin(0.5), 1890.0, 0.0), pose])
    qt, st_ = ik(LINKS, traj)
    assert st_.tolist() == [IKStatus.OK, expected]
    assert np.isfinite(qt).all()
    if expected == IKStatus.SINGULAR:
        assert qt[1, 0] == pytest.approx(math.degrees(0.5))


def test_too_far_gives_the_arm_stretched_toward_the_target():
    wr, wz = 3000.0, 800.0
    q, status = ik(LINKS, np.array(_pose_of_wrist(wr, wz)))
    assert status == IKStatus.TOO_FAR
    x, y, z, _ = spec_fk(q)
    wrist = np.array([x - L3 - L5, z - L4 + L6])
    assert np.linalg.norm(wrist) == pytest.approx(L1 + L2, abs=1e-6)
    np.testing.assert_allclose(wrist / np.linalg.norm(wrist), np.array([wr, wz]) / math.hypot(wr, wz), atol=1e-9)
