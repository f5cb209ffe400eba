"""The ZD130S capsule chain: its points by hand, its TCP against the FK and the task frames."""

import math

import numpy as np
import pytest

from coordmotion.limits.geometry import BODIES, NOMINAL_ZD130S, SOURCE_CELL_GEOMETRY, ArmGeometry, arm_segments, base2za_of
from coordmotion.limits.kinematics import fk
from coordmotion.limits.models import ZD130S
from coordmotion.planner.frames import base2task

LINKS = ZD130S.links


def test_points_by_hand_at_zero_joints():
    # JT2 = 0: lower arm vertical; JT3 = 0: upper arm horizontal (spec's joint convention)
    seg = arm_segments(LINKS, np.zeros((1, 4)), np.eye(4))[0]
    expected = {
        "column": [(0, 0, 0), (0, 0, 940)],
        "lower_arm": [(300, 0, 940), (300, 0, 940 + 1250)],
        "upper_arm": [(300, 0, 2190), (300 + 1450, 0, 2190)],
        "wrist": [(1750, 0, 2190), (1750 + 255, 0, 2190)],
        "flange": [(2005, 0, 2190), (2005, 0, 2190 - 300)],
    }
    for k, name in enumerate(BODIES):
        np.testing.assert_allclose(seg[k], expected[name], atol=1e-9, err_msg=name)


def test_points_by_hand_turned_and_tilted():
    # JT1 = 90: the arm plane along +y; JT2 = 90: lower arm forward, horizontal; JT3 = -90: upper arm down
    seg = arm_segments(LINKS, np.array([[90.0, 90.0, -90.0, 0.0]]), np.eye(4))[0]
    np.testing.assert_allclose(seg[1], [(0, 300, 940), (0, 1550, 940)], atol=1e-9)
    np.testing.assert_allclose(seg[2], [(0, 1550, 940), (0, 1550, 940 - 1450)], atol=1e-9)
    np.testing.assert_allclose(seg[4, 1], (0, 1550 + 255, 940 - 1450 - 300), atol=1e-9)


@pytest.mark.parametrize("task_in_base, origin", [
    ((1800.0, -200.0, 1100.0, 0.0), (0.0, 0.0, 0.0)),  # Table 2, robot A
    ((2000.0, 400.0, 1100.0, 180.0), (800.0, -600.0, 0.0)),  # Table 2, robot B: ZB in ZA at b_in_a
    ((-350.0, 1200.0, 700.0, 37.5), (-40.0, 25.0, 10.0)),
])
def test_tcp_is_the_fk_in_the_task_frame(task_in_base, origin):
    rng = np.random.default_rng(7)
    joints = np.column_stack([rng.uniform(-180, 180, 500), rng.uniform(-45, 95, 500),
                              rng.uniform(-100, 30, 500), rng.uniform(-360, 360, 500)])
    seg = arm_segments(LINKS, joints, base2za_of(task_in_base, origin))
    tcp_in_task = base2task(np.array(task_in_base), fk(LINKS, joints))  # eqs. (1)-(4), independently
    np.testing.assert_allclose(seg[:, -1, 1], tcp_in_task[:, :3] + np.array(origin), atol=1e-8)
    # the bodies are rigid: each keeps its link's length
    lengths = np.linalg.norm(seg[:, :, 1] - seg[:, :, 0], axis=-1)
    np.testing.assert_allclose(lengths, np.tile([940, 1250, 1450, 255, 300], (500, 1)), atol=1e-8)


def test_base_of_table2_robot_b_in_za_by_hand():
    # p_base = (2000, 400, 1100) + Rz(180) p_task, so the base origin is p_task = (2000, 400, -1100) in ZB
    seg = arm_segments(LINKS, np.zeros((1, 4)), base2za_of((2000.0, 400.0, 1100.0, 180.0), (800.0, -600.0, 0.0)))
    np.testing.assert_allclose(seg[0, 0, 0], (2800.0, -200.0, -1100.0), atol=1e-9)
    # JT1 = 0 points along +x of the base, which is -x of ZA for a frame turned by 180 deg
    np.testing.assert_allclose(seg[0, 4, 1], (2800.0 - 2005.0, -200.0, -1100.0 + 1890.0), atol=1e-9)


def test_geometry_radii_overrides_and_validation():
    assert NOMINAL_ZD130S.radii_mm.shape == (len(BODIES),)
    assert "nominal" in NOMINAL_ZD130S.source
    wider = NOMINAL_ZD130S.with_overrides({"flange": 180.0})
    assert wider.flange == 180.0 and wider.column == NOMINAL_ZD130S.column
    assert wider.source == SOURCE_CELL_GEOMETRY
    with pytest.raises(ValueError, match="unknown bodies"):
        NOMINAL_ZD130S.with_overrides({"elbow": 1.0})
    with pytest.raises(ValueError, match="ArmGeometry.wrist"):
        ArmGeometry(column=1.0, lower_arm=1.0, upper_arm=1.0, wrist=-1.0, flange=1.0)
    with pytest.raises(ValueError, match="ArmGeometry.flange"):
        ArmGeometry(column=1.0, lower_arm=1.0, upper_arm=1.0, wrist=1.0, flange=math.nan)
    with pytest.raises(ValueError, match=r"\(N, 4\)"):
        arm_segments(LINKS, np.zeros(4), np.eye(4))
