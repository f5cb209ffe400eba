"""Station clearance through check and plan, with cells made here (the cycle_4ms layout).

B's TCP runs straight in ZA from (800, -600, 100) to (1300, 500, 100) mm (its start and goal
in ZB plus frames.b_in_a). A "table" obstacle under the middle of that path, its top at
z = -30 mm, lies 130 mm below the TCP; the flange (radius 100 mm here) ends at the TCP, so the
least distance is 130 - 100 = 30 mm, under the clearance of 50 mm: no-go naming the obstacle.
The least distance is re-derived from the written joints by the spec's FK (tests/first_principles.py,
no project code) and a sampled point-box distance along the flange's axis.
"""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest

from coordmotion import cli
from tests.first_principles import LINKS, base_to_task, fk_spec, read_csv
from tests.helpers import FAST_CELL, without_extra_files

FLANGE_RADIUS_MM = 100.0
TABLE_MIN, TABLE_MAX = [950.0, -150.0, -300.0], [1150.0, 50.0, -30.0]
GEOMETRY = f"\n[robots.A.geometry]\nflange = {FLANGE_RADIUS_MM}\n\n[robots.B.geometry]\nflange = {FLANGE_RADIUS_MM}\n"


def _obstacle(name, lo, hi) -> str:
    return f'\n[[obstacles]]\nname = "{name}"\nmin = {list(lo)}\nmax = {list(hi)}\n'


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """plan of the plain cell, of the cell with a far obstacle and of the one with the table."""
    base = FAST_CELL.read_text(encoding="utf-8")
    cells = {"plain": base,
             "far": base + GEOMETRY + "\n[part]\nwidth = 300.0\nheight = 200.0\n"
             + _obstacle("fence", [20000.0, 20000.0, 0.0], [20100.0, 20100.0, 100.0]),
             "near": base + GEOMETRY + _obstacle("table", TABLE_MIN, TABLE_MAX)}
    out = {}
    root = tmp_path_factory.mktemp("station")
    for name, text in cells.items():
        path = root / f"{name}.toml"
        path.write_text(text, encoding="utf-8")
        # the table is checked without repair: the repair bends B's path around it (a go, tested
        # in tests/planner/repair/test_clearance_repair.py); here the check's own no-go is tested
        extra = ["--no-repair"] if name == "near" else []
        with without_extra_files():  # the tests here read the reports and the CSVs only
            status = cli.main(["plan", str(path), "--out", str(root / name), "--quiet", *extra])
        out[name] = (path, root / name, status)
    return out


def _report(runs, name) -> dict:
    return json.loads((runs[name][1] / "report.json").read_text(encoding="utf-8"))


def _flange_to_box_mm(cell: dict, joints: np.ndarray, robot: str, lo, hi, points: int = 101) -> np.ndarray:
    """Least distance (N,) from robot's flange capsule to the box, by the spec's FK: the flange
    is the vertical segment from the TCP up by l6, sampled at ``points`` points."""
    r = cell["robots"][robot]
    cols = slice(0, 4) if robot == "A" else slice(4, 8)
    tcp_base = fk_spec(joints[:, cols])[:, :3]
    tcp_za = base_to_task(r["task_frame"], tcp_base)
    if robot == "B":
        tcp_za = tcp_za + np.asarray(cell["frames"]["b_in_a"])
    up = np.linspace(0.0, LINKS["l6"], points)
    pts = tcp_za[:, None, :] + up[None, :, None] * np.array([0.0, 0.0, 1.0])
    gap = np.maximum(np.maximum(np.asarray(lo) - pts, pts - np.asarray(hi)), 0.0)
    return np.linalg.norm(gap, axis=2).min(axis=1) - FLANGE_RADIUS_MM


def test_an_obstacle_under_bs_path_is_a_no_go_naming_it(runs):
    path, out, status = runs["near"]
    report = _report(runs, "near")
    assert status == 1 and report["verdict"] == "no-go"
    found = [v for v in report["final"]["violations"] if v["kind"] == "clearance"]
    assert [(v["robot"], v["against"]) for v in found] == [("B", "obstacle:table")]
    assert [(v["robot"], v["against"]) for v in report["raw"]["violations"] if v["kind"] == "clearance"] \
        == [("B", "obstacle:table")]
    assert found[0]["limit"] == 50.0
    # by hand: 130 mm from the TCP down to the table's top, less the flange's 100 mm
    assert found[0]["peak"] == pytest.approx(30.0, abs=0.5)
    reason = next(r for r in report["reasons"] if "obstacle 'table'" in r)
    assert "robot B" in reason and "30.0 mm apart" in reason and "TCP B at" in reason


def test_the_least_distance_re_derived_from_the_written_joints(runs):
    path, out, _ = runs["near"]
    cell = tomllib.loads(path.read_text(encoding="utf-8"))
    assert not (out / "program.csv").exists()  # a no-go writes no program: raw.csv is what is written
    header, rows = read_csv(out / "raw.csv")
    joints = rows[:, [header.index(f"{r}.jt{j}") for r in "AB" for j in range(1, 5)]]
    brute = _flange_to_box_mm(cell, joints, "B", TABLE_MIN, TABLE_MAX)
    found = next(v for v in _report(runs, "near")["raw"]["violations"] if v["kind"] == "clearance")
    # the code's least distance is over every body; the flange is the nearest one here
    assert found["peak"] == pytest.approx(float(brute.min()), abs=1e-3)
    first = int(np.argmax(brute < 50.0))
    assert found["t_first"] == pytest.approx(rows[first, header.index("t")], abs=1e-9)


def test_a_far_obstacle_changes_nothing_byte_for_byte(runs):
    plain, far = runs["plain"][1], runs["far"][1]
    assert runs["plain"][2] == runs["far"][2]
    for name in ("program.csv", "raw.csv"):
        assert (plain / name).read_bytes() == (far / name).read_bytes()
    a, b = _report(runs, "plain"), _report(runs, "far")
    assert a["verdict"] == b["verdict"] == "go"
    assert a["final"] == b["final"] and a["raw"] == b["raw"] and a["reasons"] == b["reasons"]


@pytest.mark.parametrize("tail, key", [
    (_obstacle("pallet", [0.0, 0.0, 0.0], [10.0, -10.0, 10.0]), "obstacles[0].max"),
    (_obstacle("pallet", [0.0, 0.0, 0.0], [1.0, 1.0, 1.0]) + _obstacle("cone", [0.0, 0.0], [1.0, 1.0, 1.0]),
     "obstacles[1].min"),
    ("\n[part]\nwidht = 300.0\nheight = 200.0\n", "part.widht"),
    ("\n[robots.B.geometry]\nwirst = 90.0\n", "robots.B.geometry.wirst"),
])
def test_bad_station_keys_exit_2_naming_the_key(tmp_path, capsys, tail, key):
    path = tmp_path / "bad.toml"
    path.write_text(FAST_CELL.read_text(encoding="utf-8") + tail, encoding="utf-8")
    out = tmp_path / "out"
    assert cli.main(["plan", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{path}: {key}: " in err[0], err
    assert not out.exists()


def test_the_part_over_a_crate_is_filed_under_no_robot(tmp_path, capsys):
    # the part (height 200) hangs 100 mm below the TCPs at z = 100: its underside at z = 0 all
    # along the level motion; the crate's top at z = -20 under the start's midpoint (400, -300)
    # and far from both flanges: 20 mm from the start on, under the clearance of 50
    path = tmp_path / "crate.toml"
    path.write_text(FAST_CELL.read_text(encoding="utf-8") + "\n[part]\nwidth = 300.0\nheight = 200.0\n"
                    + _obstacle("crate", [350.0, -350.0, -100.0], [450.0, -250.0, -20.0]), encoding="utf-8")
    assert cli.main(["check", str(path), "--no-repair", "--json", "--quiet"]) == 1
    report = json.loads(capsys.readouterr().out)
    found = [v for v in report["final"]["violations"] if v["kind"] == "clearance"]
    assert [(v["robot"], v["against"], v["t_first"]) for v in found] == [(None, "obstacle:crate", 0.0)]
    assert found[0]["peak"] == pytest.approx(20.0, abs=1e-6)
    assert any(r.startswith("the part and obstacle 'crate' come 20.0 mm apart") for r in report["reasons"])
