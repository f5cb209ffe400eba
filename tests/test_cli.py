"""cli.py: exit statuses, the one error path, check/plan/verify outputs (spec: cell-format.md).

Most tests call ``cli.main([...])`` in-process; two run ``python cli.py`` in a subprocess to
prove the exit status and that no traceback reaches the user. Tests that need the repair stage
skip only where planner/repair.py does not exist.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from coordmotion import cli
from tests.helpers import without_extra_files

ROOT = Path(__file__).resolve().parents[1]
BAD = ROOT / "tests" / "fixtures" / "bad"
GOOD = ROOT / "tests" / "fixtures" / "good"
PAPER = ROOT / "cells" / "paper_table2.toml"
SLOW = GOOD / "slow_pair.toml"  # go on the raw generator alone (see its header)
POSITION = GOOD / "joint_out_of_range.toml"  # no-go: A's goal needs JT1 = -5.71 deg > -6 deg
SPEC_HEADER = ("t,A.jt1,A.jt2,A.jt3,A.jt4,B.jt1,B.jt2,B.jt3,B.jt4,"
               "A.x,A.y,A.z,A.gamma,B.x,B.y,B.z,B.gamma")


BAD_FILES = sorted(BAD.glob("*.toml"))
HEADERLESS = {"empty.toml": ("-", "the file is empty; expected a cell")}


def bad_expectation(path: Path) -> tuple[str | None, str]:
    """(key path or None, message fragment) from a bad fixture's "# expect:" line (see its README)."""
    if path.name in HEADERLESS:
        key, fragment = HEADERLESS[path.name]
    else:
        line = path.read_bytes().split(b"\n")[1].decode("ascii")
        key, fragment = (p.strip() for p in line[len("# expect: "):].split(" | ", 1))
    return (None if key == "-" else key), fragment


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_error_line(err: str, path) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert lines[0].startswith("error: ")
    assert str(path) in lines[0], lines[0]
    return lines[0]


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=np.float64)


# --- bad input: exit 2, one line, nothing written -----------------------------------------------


@pytest.mark.parametrize("path", BAD_FILES, ids=lambda p: p.stem)
def test_check_of_a_bad_cell_exits_2_with_one_line(capsys, path):
    key, fragment = bad_expectation(path)
    code, out, err = run(capsys, "check", path)
    assert code == cli.EXIT_INPUT == 2
    assert out == ""
    line = assert_one_error_line(err, path)
    if key is not None:
        assert f": {key}" in line
    assert fragment.lower() in line.lower()


@pytest.mark.parametrize("path", BAD_FILES, ids=lambda p: p.stem)
def test_plan_of_a_bad_cell_exits_2_and_writes_nothing(capsys, tmp_path, path):
    parent = tmp_path / "outputs"
    parent.mkdir()
    out_dir = parent / "run"
    code, out, err = run(capsys, "plan", path, "--out", out_dir)
    assert code == 2
    assert_one_error_line(err, path)
    assert not out_dir.exists()
    assert list(parent.iterdir()) == []  # no hidden .run.*.partial sibling either


def test_plan_into_a_folder_that_does_not_exist_yet_creates_nothing_on_bad_input(capsys, tmp_path):
    code, _, _ = run(capsys, "plan", BAD / "speed_nan.toml", "--out", tmp_path / "a" / "b" / "run")
    assert code == 2
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("what", ["missing", "folder"])
def test_a_missing_file_or_a_folder_is_an_input_error(capsys, tmp_path, what):
    path = tmp_path / "cell.toml"
    if what == "folder":
        path.mkdir()
    for argv in (["check", path], ["plan", path, "--out", tmp_path / "out"], ["verify", path, tmp_path / "p.csv"]):
        code, out, err = run(capsys, *argv)
        assert code == 2 and out == ""
        line = assert_one_error_line(err, path)
        assert ("no such file" if what == "missing" else "is a folder") in line
    assert not (tmp_path / "out").exists()


def test_an_invalid_cell_does_not_stop_the_batch(capsys):
    # contract 1.1.4: the good cell is still checked and reported; the status is the worst, 2
    code, out, err = run(capsys, "check", SLOW, BAD / "gain_boolean.toml", "--no-repair", "--quiet")
    assert code == 2
    assert out.startswith("GO  slow-pair")
    assert "robots.B.gain" in assert_one_error_line(err, BAD / "gain_boolean.toml")


def test_plan_onto_an_existing_file_is_an_input_error(capsys, tmp_path):
    target = tmp_path / "taken"
    target.write_text("keep me", encoding="utf-8")
    code, out, err = run(capsys, "plan", SLOW, "--out", target, "--no-repair")
    assert code == 2
    assert "is not a folder" in assert_one_error_line(err, target)
    assert target.read_text(encoding="utf-8") == "keep me"


def test_subprocess_bad_cell_exit_2_without_traceback():
    bad = BAD / "velocity_limit_3_values.toml"
    proc = subprocess.run([sys.executable, "cli.py", "check", str(bad)], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [
        f"error: {bad}: robots.B.limits.velocity: expected 4 numbers (deg/s, one per joint JT1..JT4), got 3"]


def test_subprocess_check_exit_status_and_verdict_line():
    proc = subprocess.run([sys.executable, "cli.py", "check", str(PAPER), "--no-repair", "--quiet"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert "Traceback" not in proc.stderr
    assert proc.returncode == 1  # the raw generator breaks acceleration limits (see below)
    assert proc.stdout.splitlines()[0].startswith("NO-GO  paper-table2")


# --- check ------------------------------------------------------------------------------------


def test_check_no_repair_of_the_paper_cell_gives_the_raw_verdict(capsys):
    code, out, _ = run(capsys, "check", PAPER, "--no-repair", "--json", "--quiet")
    report = json.loads(out)
    assert code == 1 and report["verdict"] == "no-go"
    assert report["repairs"] == []
    # By hand: B starts at RB (2000, 400) (ZB turned 180 deg) and heads along ZB
    # (300, 1700)/|.| = (0.17379, 0.98478), i.e. (-0.17379, -0.98478) in RB, at 200 mm/s. Its JT1
    # rate (x vy - y vx) / r^2 = (2000 * -196.957 - 400 * -34.757) / 2039.61^2 = -0.091349 rad/s
    # = -5.2339 deg/s, reached in one 1 ms step from rest: 5234 deg/s^2, over the 400 limit.
    raw = {(v["robot"], v["joint"], v["kind"]): v for v in report["raw"]["violations"]}
    b1 = raw[("B", 1, "acceleration")]
    assert b1["t_first"] == pytest.approx(0.001)
    assert b1["peak"] == pytest.approx(5233.9, rel=0.01)
    assert b1["limit"] == 400.0
    # with no repair the final program is the raw one: it carries the raw violations
    final = {(v["robot"], v["joint"], v["kind"]) for v in report["final"]["violations"]}
    assert set(raw) <= final
    assert report["duration_s"] is None


def test_check_no_repair_go_follows_the_raw_generator(capsys):
    code, out, _ = run(capsys, "check", SLOW, "--no-repair", "--json", "--quiet")
    report = json.loads(out)
    assert code == 0 and report["verdict"] == "go"
    assert report["raw"]["violations"] == [] and report["final"]["violations"] == []
    assert report["reasons"] == [] and report["repairs"] == []
    # 20 mm at 5 mm/s from t = 0 in steps of 10 ms: 4.00 s
    assert report["duration_s"] == pytest.approx(4.0, abs=0.011)


def test_check_text_prints_the_verdict_first(capsys):
    code, out, _ = run(capsys, "check", SLOW, "--no-repair", "--quiet")
    assert code == 0
    assert out.splitlines()[0].startswith("GO  slow-pair")
    code, out, _ = run(capsys, "check", POSITION, "--no-repair", "--quiet")
    assert code == 1
    first = out.splitlines()[0]
    assert first.startswith("NO-GO  joint-out-of-range")
    assert any("robot A JT1" in line and "reason" in line for line in out.splitlines())


def test_check_json_one_object_for_one_cell_a_list_for_several(capsys):
    code, out, _ = run(capsys, "check", SLOW, "--json", "--no-repair", "--quiet")
    assert code == 0
    assert isinstance(json.loads(out), dict)
    code, out, _ = run(capsys, "check", SLOW, POSITION, "--json", "--no-repair", "--quiet")
    data = json.loads(out)
    assert code == 1  # any no-go
    assert isinstance(data, list) and [d["cell"] for d in data] == ["slow-pair", "joint-out-of-range"]
    assert [d["verdict"] for d in data] == ["go", "no-go"]
    code, out, _ = run(capsys, "check", SLOW, SLOW, "--json", "--no-repair", "--quiet")
    assert code == 0 and isinstance(json.loads(out), list) and len(json.loads(out)) == 2


def test_check_junit_one_testcase_per_cell_and_failures_for_no_go(capsys, tmp_path):
    junit = tmp_path / "ci" / "cells.xml"
    code, _, _ = run(capsys, "check", SLOW, POSITION, "--no-repair", "--quiet", "--junit", junit)
    assert code == 1
    root = ET.parse(junit).getroot()
    suite = root if root.tag == "testsuite" else root.find("testsuite")
    cases = suite.findall("testcase")
    # named by file (contract 1.1.4): two files with the same cell name do not collide
    names = [c.get("name") for c in cases]
    assert names[0].endswith("tests/fixtures/good/slow_pair.toml"), names
    assert names[1].endswith("tests/fixtures/good/joint_out_of_range.toml"), names
    assert int(suite.get("tests")) == 2 and int(suite.get("failures")) == 1
    assert cases[0].find("failure") is None
    failure = cases[1].find("failure")
    assert failure is not None and "robot A JT1" in failure.get("message")
    assert [p.name for p in junit.parent.iterdir()] == ["cells.xml"]  # no temporary left


def test_check_with_repair_prints_a_verdict_first(capsys):
    code, out, _ = run(capsys, "check", PAPER, "--quiet")
    first = out.splitlines()[0]
    verdict = first.split()[0]
    # The paper's cell is feasible: the repaired program meets every limit (the README's example).
    assert verdict == "GO" and first.split()[1] == "paper-table2"
    assert code == 0


# --- plan -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def slow_plan(planned):
    # the session's ``cli.py plan --no-repair`` of the slow pair (its folder only read here)
    return planned(SLOW, repair=False)


@pytest.fixture(scope="module")
def paper_raw_plan(planned):
    return planned(PAPER, repair=False)


@pytest.fixture(scope="module")
def paper_repaired_plan(planned):
    return planned(PAPER)


def assert_spec_csv(path: Path, sample_time: float) -> np.ndarray:
    header, rows = read_csv(path)
    assert ",".join(header) == SPEC_HEADER
    assert rows.ndim == 2 and rows.shape[1] == 17 and rows.shape[0] >= 2
    expected_t = np.arange(rows.shape[0]) * sample_time
    np.testing.assert_allclose(rows[:, 0], expected_t, rtol=0, atol=1e-6)
    assert np.isfinite(rows).all()
    return rows


def test_plan_writes_raw_csv_program_csv_and_report(slow_plan):
    code, out = slow_plan
    assert code == 0
    assert {"raw.csv", "program.csv", "report.json"} <= {p.name for p in out.iterdir()}
    assert [p.name for p in out.parent.iterdir()] == ["run"]  # no partial or old sibling
    rows = assert_spec_csv(out / "raw.csv", 0.01)
    # 20 mm at 5 mm/s at 10 ms: 400 steps, 401 rows from t = 0 to 4.00 s
    assert rows.shape[0] == 401
    # first row: both TCPs at their starts (0, 0, 100, 0), in ZA and ZB
    np.testing.assert_allclose(rows[0, 9:17], [0, 0, 100, 0, 0, 0, 100, 0], atol=1e-6)
    # last row: both at (0, 20, 100); gamma stays 0 (the TCP line never turns)
    np.testing.assert_allclose(rows[-1, 9:17], [0, 20, 100, 0, 0, 20, 100, 0], atol=0.011)
    # joints by hand: A's TCP at RA (1800, -200, 1200): JT1 = atan2(-200, 1800) = -6.3402 deg,
    # JT4 = gamma - JT1 = 6.3402 deg; B's at RB (1800, -200, 1200) with gamma 180 deg:
    # JT1 = -6.3402 deg, JT4 = 186.3402 deg.
    jt1 = math.degrees(math.atan2(-200.0, 1800.0))
    np.testing.assert_allclose(rows[0, [1, 4, 5, 8]], [jt1, -jt1, jt1, 180.0 - jt1], atol=1e-5)
    # A's goal RA (1800, -180): JT1 = -atan(0.1); B's RB (1800, -220): JT1 = -atan(220/1800)
    np.testing.assert_allclose(rows[-1, [1, 5]], [-math.degrees(math.atan(0.1)),
                                                  -math.degrees(math.atan(220.0 / 1800.0))], atol=1e-3)
    program = assert_spec_csv(out / "program.csv", 0.01)
    np.testing.assert_array_equal(program, rows)  # no repair: the program is the raw motion
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert report["cell"] == "slow-pair" and report["verdict"] == "go"


def test_plan_of_a_no_go_cell_writes_raw_and_report_but_no_program(paper_raw_plan):
    code, out = paper_raw_plan
    assert code == 1
    names = {p.name for p in out.iterdir()}
    assert {"raw.csv", "report.json"} <= names and "program.csv" not in names
    rows = assert_spec_csv(out / "raw.csv", 0.001)
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert report["verdict"] == "no-go"
    assert rows.shape[0] == round(report["raw"]["duration_s"] / 0.001) + 1


@pytest.fixture()
def no_extra_files():
    """Plans without the AS programs and plots (about 1 CPU s a plan saved): the folder rules
    below hold for whatever files the tool writes, and those files are drawn and tested in
    tests/planner/export and on the session's ``planned`` folders."""
    with without_extra_files():
        yield


def test_plan_twice_replaces_the_folder_whole(capsys, tmp_path, no_extra_files):
    out = tmp_path / "run"
    assert run(capsys, "plan", SLOW, "--out", out, "--no-repair", "--quiet")[0] == 0
    assert (out / "program.csv").exists()
    assert run(capsys, "plan", POSITION, "--out", out, "--no-repair", "--quiet")[0] == 1
    names = {p.name for p in out.iterdir()}
    assert "program.csv" not in names  # the go run's program is not left beside a no-go report
    assert json.loads((out / "report.json").read_text(encoding="utf-8"))["cell"] == "joint-out-of-range"
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_a_file_of_the_users_in_a_previous_output_is_kept_and_needs_force(capsys, tmp_path, no_extra_files):
    # Behaviour changed: a re-plan used to replace the whole folder, deleting the user's file.
    out = tmp_path / "run"
    assert run(capsys, "plan", SLOW, "--out", out, "--no-repair", "--quiet")[0] == 0
    (out / "notes.txt").write_text("mine", encoding="utf-8")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    code, stdout, err = run(capsys, "plan", POSITION, "--out", out, "--no-repair", "--quiet")
    assert code == 2 and stdout == ""
    line = assert_one_error_line(err, out)
    assert "notes.txt" in line and "--force" in line
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert run(capsys, "plan", POSITION, "--out", out, "--no-repair", "--quiet", "--force")[0] == 1
    assert (out / "notes.txt").read_text(encoding="utf-8") == "mine"
    assert not (out / "program.csv").exists()  # ours, from the go run: replaced by nothing
    assert json.loads((out / "report.json").read_text(encoding="utf-8"))["cell"] == "joint-out-of-range"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_plan_with_repair_writes_a_program_that_verifies(capsys, paper_repaired_plan):
    code, out = paper_repaired_plan
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert code == (0 if report["verdict"] == "go" else 1)
    assert (out / "program.csv").exists(), "the paper's example should have a program after repair"
    program = assert_spec_csv(out / "program.csv", 0.001)
    assert report["duration_s"] == pytest.approx((program.shape[0] - 1) * 0.001, abs=1e-6)
    # the raw generator breaks acceleration limits at its first step; the program must not
    code, text, err = run(capsys, "verify", PAPER, out / "program.csv", "--json")
    result = json.loads(text)
    assert code == (0 if report["verdict"] == "go" else 1), result
    assert result["verdict"] == report["verdict"]


# --- verify -----------------------------------------------------------------------------------


def _kinds(violations) -> set:
    return {(v["robot"], v["joint"], v["kind"]) for v in violations}


def test_verify_of_a_raw_csv_gives_the_raw_verdict(capsys, slow_plan, paper_raw_plan):
    _, slow = slow_plan
    code, out, err = run(capsys, "verify", SLOW, slow / "raw.csv")
    assert code == 0, out + err
    assert out.splitlines()[0].startswith("GO")
    _, paper = paper_raw_plan
    report = json.loads((paper / "report.json").read_text(encoding="utf-8"))
    code, out, _ = run(capsys, "verify", PAPER, paper / "raw.csv", "--json")
    result = json.loads(out)
    assert code == 1 and result["verdict"] == "no-go"
    assert _kinds(result["violations"]) == _kinds(report["raw"]["violations"])


def _corrupt(src: Path, dst: Path, how: str) -> Path:
    text = src.read_text(encoding="utf-8")
    lines = text.splitlines()
    if how == "letters":
        cells = lines[3].split(",")
        cells[2] = "abc"
        lines[3] = ",".join(cells)
    elif how == "short-row":
        lines[3] = ",".join(lines[3].split(",")[:-1])
    elif how == "header":
        lines[0] = lines[0].replace("A.jt1", "A.j1")
    elif how == "header-only":
        lines = lines[:1]
    elif how == "empty":
        lines = []
    elif how == "nan":
        cells = lines[3].split(",")
        cells[1] = "nan"
        lines[3] = ",".join(cells)
    if how == "not-utf8":
        dst.write_bytes(b"\xff\xfe" + text.encode("utf-8"))
    else:
        dst.write_text("\n".join(lines) + ("\n" if lines else ""), encoding="utf-8")
    return dst


CORRUPTIONS = ["letters", "short-row", "header", "header-only", "empty", "nan", "not-utf8"]
@pytest.mark.parametrize("how", CORRUPTIONS)
def test_verify_of_a_corrupted_csv_exits_2(capsys, tmp_path, slow_plan, how):
    bad = _corrupt(slow_plan[1] / "raw.csv", tmp_path / f"{how}.csv", how)
    code, out, err = run(capsys, "verify", SLOW, bad)
    assert code == 2 and out == ""
    assert "Traceback" not in err and "error: " in err


@pytest.mark.parametrize("how", CORRUPTIONS)
def test_verify_of_a_corrupted_csv_names_the_file_on_one_line(capsys, tmp_path, slow_plan, how):
    bad = _corrupt(slow_plan[1] / "raw.csv", tmp_path / f"{how}.csv", how)
    with warnings.catch_warnings(record=True) as caught:  # outside pytest a warning is more stderr
        warnings.simplefilter("always")
        code, _, err = run(capsys, "verify", SLOW, bad)
    assert code == 2
    assert [str(w.message) for w in caught] == []
    assert_one_error_line(err, bad)


def test_verify_of_a_missing_csv_exits_2(capsys, tmp_path):
    code, _, err = run(capsys, "verify", SLOW, tmp_path / "none.csv")
    assert code == 2
    assert_one_error_line(err, tmp_path / "none.csv")


def test_verify_of_rows_off_the_time_grid_is_no_go(capsys, tmp_path, slow_plan):
    lines = (slow_plan[1] / "raw.csv").read_text(encoding="utf-8").splitlines()
    del lines[5]  # one sample missing: the rows after it sit 10 ms late
    bad = tmp_path / "gap.csv"
    bad.write_text("\n".join(lines) + "\n", encoding="utf-8")
    code, out, _ = run(capsys, "verify", SLOW, bad)
    assert code == 1
    assert "row 5: t = 0.05 s, expected 0.04 s" in out


def test_an_internal_error_is_one_line_and_traceback_prints_it_whole(capsys, monkeypatch):
    import coordmotion.planner.pipeline

    def broken(*args, **kwargs):
        raise RuntimeError("a bug")

    monkeypatch.setattr(coordmotion.planner.pipeline, "plan", broken)
    code, out, err = run(capsys, "check", SLOW, "--quiet")
    assert code == 3 and out == ""
    assert err.count("\n") == 1 and "internal error (RuntimeError: a bug)" in err and "--traceback" in err
    code, out, err = run(capsys, "check", SLOW, "--quiet", "--traceback")
    assert code == 3 and out == ""
    assert err.startswith("Traceback (most recent call last):") and "RuntimeError: a bug" in err
