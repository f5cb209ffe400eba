"""The coordinated generator (paper section 2.1) against the spec's reference discretisation.

``reference_run`` below is a plain re-implementation of the pseudo-code in cell-format.md
("The generator, reference discretisation"), reading the cell's TOML data itself; the code's
raw trajectory (planner.raw.generate_raw) must stay within 0.5 mm of it. The joint columns
are checked against the TCP columns through the spec's FK, written out here again.
"""

import math
import tomllib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coordmotion.planner.cell import load_cell, parse_cell
from coordmotion.planner.raw import generate_raw

L1, L2, L3, L4, L5, L6 = 1250.0, 1450.0, 300.0, 940.0, 255.0, 300.0  # spec, Table 1
SPEC_TOLERANCE_MM = 0.5
END_MM = 0.01  # spec: goals within 0.01 mm and |dl| < 0.01 mm


# --- the independent routes ----------------------------------------------------------------------

def norm(v: np.ndarray) -> float:
    return math.sqrt(float(v @ v))


def reference_run(data: dict) -> dict:
    """The spec's reference discretisation, step by step. Positions in ZA (mm), gammas in deg.

    Row k is the state after k steps (row 0 = the start). gamma is taken from the line between
    the TCPs of the same row (the orientation follows the line).
    """
    dt = data.get("sample_time", 0.001)
    max_steps = int(math.floor(data.get("max_duration", 600.0) / dt + 1e-9))
    off = np.array(data["frames"]["b_in_a"], dtype=float)
    ra, rb = data["robots"]["A"], data["robots"]["B"]
    A = np.array(ra["start"][:3], dtype=float)
    B = np.array(rb["start"][:3], dtype=float) + off
    goal_a = np.array(ra["goal"][:3], dtype=float)
    goal_b = np.array(rb["goal"][:3], dtype=float) + off
    v0 = B - A
    l0 = norm(v0)
    heading0 = heading = math.atan2(v0[1], v0[0])
    i_a = i_b = 0.0

    def ended(A, B):
        return (norm(goal_a - A) < END_MM and norm(goal_b - B) < END_MM
                and abs(norm(B - A) - l0) < END_MM)

    def programmed(p, goal, speed):
        e = goal - p
        n = norm(e)
        return speed * e / n if n > speed * dt else e / dt

    rows_a, rows_b, rows_h = [A], [B], [heading0]
    k = 0
    while not ended(A, B) and k < max_steps:
        v = B - A
        length = norm(v)
        u = v / length
        dl = length - l0
        i_a += dl * dt
        i_b += dl * dt
        vc_a = ra["gain"] * (dl + i_a / ra["integral_time"])
        vc_b = rb["gain"] * (dl + i_b / rb["integral_time"])
        vp_a = programmed(A, goal_a, ra["speed"])
        vp_b = programmed(B, goal_b, rb["speed"])
        A = A + (vp_a + vc_a * u) * dt
        B = B + (vp_b - vc_b * u) * dt
        k += 1
        w = B - A
        h = math.atan2(w[1], w[0])
        heading = h + 2.0 * math.pi * round((heading - h) / (2.0 * math.pi))  # unwrapped
        rows_a.append(A)
        rows_b.append(B)
        rows_h.append(heading)
    a, b = np.array(rows_a), np.array(rows_b)
    turn = np.degrees(np.array(rows_h) - heading0)
    return {
        "dt": dt, "ended": ended(A, B), "a": a, "b_in_za": b, "b_in_zb": b - off,
        "gamma_a": ra["start"][3] + turn, "gamma_b": rb["start"][3] + turn,
        "distance_change": np.linalg.norm(b - a, axis=1) - l0,
    }


def spec_fk(q: np.ndarray) -> np.ndarray:
    """The spec's FK: joints (N, 4) deg -> TCP (N, 4) in the base frame."""
    a1, a2, a3 = (np.radians(q[:, i]) for i in range(3))
    r = L3 + L1 * np.sin(a2) + L2 * np.cos(a3) + L5
    return np.column_stack([r * np.cos(a1), r * np.sin(a1), L4 + L1 * np.cos(a2) + L2 * np.sin(a3) - L6,
                            q[:, 0] + q[:, 3]])


def base_to_task(frame, p: np.ndarray) -> np.ndarray:
    """Eqs. (1)-(4) solved for the task-frame pose: (N, 4) base -> (N, 4) task."""
    X, Y, Z, g = frame
    c, s = math.cos(math.radians(g)), math.sin(math.radians(g))
    dx, dy = p[:, 0] - X, p[:, 1] - Y
    return np.column_stack([c * dx + s * dy, -s * dx + c * dy, p[:, 2] - Z, p[:, 3] - g])


def rot_z(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# --- cells ---------------------------------------------------------------------------------------

def robot(frame, start, goal, speed, gain=20.0, integral_time=0.2, limits=None):
    out = {"model": "zd130s", "task_frame": [float(v) for v in frame], "start": [float(v) for v in start],
           "goal": [float(v) for v in goal], "speed": float(speed), "gain": float(gain),
           "integral_time": float(integral_time)}
    if limits:
        out["limits"] = limits
    return out


def frame_placing(point_in_task, gamma, radius, azimuth, z_base):
    """A task frame (X, Y, Z, gamma) in the base that puts ``point_in_task`` at the given base spot."""
    target = np.array([radius * math.cos(math.radians(azimuth)), radius * math.sin(math.radians(azimuth)), z_base])
    origin = target - rot_z(gamma) @ np.asarray(point_in_task, dtype=float)
    return [*origin, gamma]


def random_cell(seed: int) -> dict:
    """A reachable cell whose goals keep the start distance (B's goal = A's goal + (B0 - A0) turned)."""
    rng = np.random.default_rng(seed)
    dt = 1e-3 if seed % 2 == 0 else 4e-3
    a0 = np.array([*rng.uniform(-200, 200, 2), rng.uniform(0, 200)])
    b0_zb = np.array([*rng.uniform(-200, 200, 2), rng.uniform(0, 200)])
    direction = rng.uniform(-180, 180)
    length = rng.uniform(400.0, 1200.0)
    b_in_a = a0 + length * np.array([math.cos(math.radians(direction)), math.sin(math.radians(direction)), 0.0]) \
        + np.array([0.0, 0.0, rng.uniform(-100, 100)]) - b0_zb
    b0 = b0_zb + b_in_a
    goal_a = a0 + np.array([*rng.uniform(-150, 150, 2), rng.uniform(-80, 80)])
    turn = rng.uniform(-25.0, 25.0)
    goal_b_za = goal_a + rot_z(turn) @ (b0 - a0)
    travel_a, travel_b = np.linalg.norm(goal_a - a0), np.linalg.norm(goal_b_za - b0)
    speed_a = rng.uniform(40.0, 120.0)
    speed_b = max(speed_a * travel_b / travel_a * rng.uniform(0.8, 1.25), 5.0)
    mid_a, mid_b = (a0 + goal_a) / 2, (b0 + goal_b_za) / 2 - b_in_a
    ga, gb = rng.uniform(-180, 180, 2)
    frame_a = frame_placing(mid_a, ga, rng.uniform(1700, 2300), rng.uniform(-120, 120), rng.uniform(900, 1400))
    frame_b = frame_placing(mid_b, gb, rng.uniform(1700, 2300), rng.uniform(-120, 120), rng.uniform(900, 1400))
    return {
        "name": f"random-{seed}", "sample_time": dt, "distance_tolerance": 2.0, "max_duration": 120.0,
        "frames": {"b_in_a": [float(v) for v in b_in_a]},
        "robots": {
            "A": robot(frame_a, [*a0, rng.uniform(-90, 90)], goal_a, speed_a,
                       rng.uniform(10, 40), rng.uniform(0.1, 0.5)),
            "B": robot(frame_b, [*b0_zb, rng.uniform(-90, 90)], goal_b_za - b_in_a, speed_b,
                       rng.uniform(10, 40), rng.uniform(0.1, 0.5)),
        },
    }


def run_code(data: dict):
    cell = parse_cell(data, "<test>", data.get("name", "test"))
    return cell, generate_raw(cell)


def compare_with_reference(data: dict, raw, ref: dict) -> None:
    traj = raw.trajectory
    n_code, n_ref = traj.tcp.shape[0], ref["a"].shape[0]
    assert abs(n_code - n_ref) <= 1, (n_code, n_ref)  # same duration within one sample
    n = min(n_code, n_ref)
    err_a = np.linalg.norm(traj.tcp[:n, 0:3] - ref["a"][:n], axis=1)
    err_b = np.linalg.norm(traj.tcp[:n, 4:7] - ref["b_in_zb"][:n], axis=1)
    assert err_a.max() < SPEC_TOLERANCE_MM and err_b.max() < SPEC_TOLERANCE_MM, (err_a.max(), err_b.max())
    np.testing.assert_allclose(traj.tcp[:n, 3], ref["gamma_a"][:n], atol=0.02)
    np.testing.assert_allclose(traj.tcp[:n, 7], ref["gamma_b"][:n], atol=0.02)


def check_fk_consistency(data: dict, raw) -> None:
    traj = raw.trajectory
    for i, name in enumerate("AB"):
        frame = data["robots"][name]["task_frame"]
        pose = base_to_task(frame, spec_fk(traj.joints[:, 4 * i: 4 * i + 4]))
        assert np.linalg.norm(pose[:, :3] - traj.tcp[:, 4 * i: 4 * i + 3], axis=1).max() < 0.05
        np.testing.assert_allclose(pose[:, 3], traj.tcp[:, 4 * i + 3], atol=1e-6)


def check_end(data: dict, raw) -> None:
    traj = raw.trajectory
    off = np.array(data["frames"]["b_in_a"])
    assert raw.reached
    assert np.linalg.norm(traj.tcp[-1, 0:3] - data["robots"]["A"]["goal"][:3]) < END_MM
    assert np.linalg.norm(traj.tcp[-1, 4:7] - data["robots"]["B"]["goal"][:3]) < END_MM
    b_za = traj.tcp[:, 4:7] + off
    length = np.linalg.norm(b_za - traj.tcp[:, 0:3], axis=1)
    dl = length - length[0]
    np.testing.assert_allclose(traj.distance_change, dl, atol=1e-6)
    assert abs(dl[-1]) < END_MM
    # and it ends at the first such sample: the row before did not meet the end condition
    before = (np.linalg.norm(traj.tcp[-2, 0:3] - data["robots"]["A"]["goal"][:3]) < END_MM
              and np.linalg.norm(traj.tcp[-2, 4:7] - data["robots"]["B"]["goal"][:3]) < END_MM
              and abs(dl[-2]) < END_MM)
    assert not before


def check_orientation_follows_line(data: dict, raw) -> None:
    traj = raw.trajectory
    off = np.array(data["frames"]["b_in_a"])
    line = traj.tcp[:, 4:6] + off[:2] - traj.tcp[:, 0:2]
    heading = np.degrees(np.unwrap(np.arctan2(line[:, 1], line[:, 0])))
    turn = heading - heading[0]
    np.testing.assert_allclose(traj.tcp[:, 3] - data["robots"]["A"]["start"][3], turn, atol=1e-6)
    np.testing.assert_allclose(traj.tcp[:, 7] - data["robots"]["B"]["start"][3], turn, atol=1e-6)


# --- the paper cell ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def paper(paper_cell_path):
    data = tomllib.loads(paper_cell_path.read_text())
    raw = generate_raw(load_cell(paper_cell_path))
    return data, raw, reference_run(data)


def test_paper_cell_within_half_a_millimetre_of_the_reference(paper):
    data, raw, ref = paper
    assert ref["ended"]
    compare_with_reference(data, raw, ref)


def test_paper_cell_regression_duration_and_distance_change(paper):
    data, raw, ref = paper
    dt = ref["dt"]
    ref_duration = (ref["a"].shape[0] - 1) * dt
    assert abs(raw.trajectory.duration_s - ref_duration) <= dt + 1e-12
    assert np.abs(raw.trajectory.distance_change).max() == pytest.approx(
        np.abs(ref["distance_change"]).max(), abs=0.01)
    # Table 2 under the reference discretisation: 23 282 samples at 1 ms, 23.281 s; the distance
    # changes by at most 3.632 mm, over the default 2 mm tolerance (so the rigid-length repair runs)
    assert ref["a"].shape[0] == 23282 and ref_duration == pytest.approx(23.281, abs=1e-9)
    assert np.abs(ref["distance_change"]).max() == pytest.approx(3.632, abs=5e-4)
    assert np.abs(ref["distance_change"]).max() > data.get("distance_tolerance", 2.0)
    # sanity by hand: B's line (300, 1700) mm at 200 mm/s alone takes 8.63 s, A's (300, 500) at
    # 10 mm/s 58.3 s; the corrector pulls A along behind B, so the run ends between the two
    assert math.hypot(300, 1700) / 200.0 < ref_duration < math.hypot(300, 500) / 10.0


def test_paper_cell_invariants(paper):
    data, raw, _ = paper
    check_end(data, raw)
    check_orientation_follows_line(data, raw)
    check_fk_consistency(data, raw)
    # the line turns from B0 - A0 = (800, -600) to goal_B - goal_A = (300 + 800 - 300, 1700 - 600 - 500)
    # = (800, 600): by 2 atan2(600, 800) = 73.74 deg, the gamma of both TCPs at the end
    turn = 2.0 * math.degrees(math.atan2(600.0, 800.0))
    assert turn == pytest.approx(73.74, abs=0.005)
    assert raw.trajectory.tcp[-1, 3] == pytest.approx(turn, abs=0.01)
    assert raw.trajectory.tcp[-1, 7] == pytest.approx(turn, abs=0.01)


def test_paper_cell_check_is_go_with_the_rigid_length_repair_and_the_gamma_warning(paper_cell_path, capsys):
    import json

    from coordmotion import cli

    assert cli.main(["check", str(paper_cell_path), "--json", "--quiet"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["verdict"] == "go" and report["reasons"] == []
    assert report["raw"]["duration_s"] == pytest.approx(23.281, abs=1e-9)
    assert ("replan", "rigid-length") in {(r["kind"], r.get("method")) for r in report["repairs"]}
    # Table 2's goal gamma 0 cannot be kept while the orientation follows the line (73.74 deg)
    for robot in "AB":
        assert any(w.startswith(f"robot {robot}:") and "gamma" in w and "73.74" in w for w in report["warnings"])
    assert report["final"]["max_distance_error_mm"] <= 2.0


# --- generated cells -----------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(6))
def test_generated_cells_follow_the_reference(seed):
    data = random_cell(seed)
    ref = reference_run(data)
    assert ref["ended"], "the generated cell must end (goals consistent with the start distance)"
    _, raw = run_code(data)
    compare_with_reference(data, raw, ref)
    check_end(data, raw)
    check_orientation_follows_line(data, raw)
    check_fk_consistency(data, raw)


@settings(max_examples=8, deadline=None)
@given(st.integers(100, 10**6))
def test_generated_cells_hypothesis(seed):
    data = random_cell(seed)
    ref = reference_run(data)
    assert ref["ended"]
    _, raw = run_code(data)
    compare_with_reference(data, raw, ref)
    check_end(data, raw)


# --- symmetric cells -----------------------------------------------------------------------------
# World = ZA = ZB (b_in_a = 0). Robot A's base at (-2300, 0, -1000) facing +X; robot B's base at
# (+2300, 0, -1000) turned 180 deg: task frames [2300, 0, 1000, 0] and [2300, 0, 1000, 180].

FRAME_A = [2300.0, 0.0, 1000.0, 0.0]
FRAME_B = [2300.0, 0.0, 1000.0, 180.0]


def test_mirror_symmetric_cell_stays_mirror_symmetric():
    # mirror x -> -x swaps A and B; mirrored goals keep the start distance; gamma_B0 = 180 - gamma_A0
    data = {
        "sample_time": 0.001, "frames": {"b_in_a": [0.0, 0.0, 0.0]},
        "robots": {"A": robot(FRAME_A, [-500, 0, 100, 10], [-500, 300, 180], 50.0),
                   "B": robot(FRAME_B, [500, 0, 100, 170], [500, 300, 180], 50.0)},
    }
    _, raw = run_code(data)
    tcp, q = raw.trajectory.tcp, raw.trajectory.joints
    np.testing.assert_allclose(tcp[:, 4], -tcp[:, 0], atol=1e-9)
    np.testing.assert_allclose(tcp[:, [5, 6]], tcp[:, [1, 2]], atol=1e-9)
    np.testing.assert_allclose(tcp[:, 7], 180.0 - tcp[:, 3], atol=1e-9)
    # in the base frames the mirror is y -> -y: JT1 -> -JT1, JT2, JT3 kept, JT4 -> -JT4 (mod 360)
    np.testing.assert_allclose(q[:, 4], -q[:, 0], atol=1e-7)
    np.testing.assert_allclose(q[:, [5, 6]], q[:, [1, 2]], atol=1e-7)
    np.testing.assert_allclose(np.mod(q[:, 7] + q[:, 3] + 180.0, 360.0) - 180.0, 0.0, atol=1e-7)
    check_end(data, raw)
    check_fk_consistency(data, raw)


def test_point_symmetric_cell_stays_symmetric():
    # the half-turn about the vertical through the middle swaps A and B; the goals turn the line by
    # 40 deg, so the corrector works (the straight lines would shorten the object)
    c, s = math.cos(math.radians(40)), math.sin(math.radians(40))
    data = {
        "sample_time": 0.001, "frames": {"b_in_a": [0.0, 0.0, 0.0]},
        "robots": {"A": robot(FRAME_A, [-500, 0, 100, 5], [-500 * c, -500 * s, 150], 60.0),
                   "B": robot(FRAME_B, [500, 0, 100, 185], [500 * c, 500 * s, 150], 60.0)},
    }
    ref = reference_run(data)
    assert np.abs(ref["distance_change"]).max() > 0.01  # the corrector has something to do
    _, raw = run_code(data)
    compare_with_reference(data, raw, ref)
    tcp, q = raw.trajectory.tcp, raw.trajectory.joints
    np.testing.assert_allclose(tcp[:, [4, 5]], -tcp[:, [0, 1]], atol=1e-7)
    np.testing.assert_allclose(tcp[:, 6], tcp[:, 2], atol=1e-7)
    np.testing.assert_allclose(tcp[:, 7], tcp[:, 3] + 180.0, atol=1e-7)
    # the half-turn maps A's base onto B's: the joints are equal (JT4 mod 360)
    np.testing.assert_allclose(q[:, [4, 5, 6]], q[:, [0, 1, 2]], atol=1e-6)
    np.testing.assert_allclose(np.mod(q[:, 7] - q[:, 3] + 180.0, 360.0) - 180.0, 0.0, atol=1e-6)
    check_end(data, raw)
    check_orientation_follows_line(data, raw)
    check_fk_consistency(data, raw)
