"""cli.py verify on programs that are wrong at their ends: every row fine, the task not done."""

from __future__ import annotations

from coordmotion import cli
from tests.helpers import PAPER_CELL as PAPER


def _program_rows(planned) -> list[str]:
    code, out = planned(PAPER)
    assert code == 0
    return (out / "program.csv").read_text().splitlines()


def test_a_program_of_only_its_last_row_does_not_start_at_the_start(tmp_path, capsys, planned):
    lines = _program_rows(planned)
    last = lines[-1].split(",")
    last[0] = "0.0"  # one row at t = 0: already at the goals, never at the starts
    bad = tmp_path / "goal_only.csv"
    bad.write_text(lines[0] + "\n" + ",".join(last) + "\n")
    capsys.readouterr()
    assert cli.main(["verify", str(PAPER), str(bad)]) == 1
    text = capsys.readouterr().out
    assert text.startswith("NO-GO")
    assert "robot A's program does not start at its start pose" in text
    assert "robot B's program does not start at its start pose" in text


def test_a_program_cut_short_does_not_reach_the_goal(tmp_path, capsys, planned):
    lines = _program_rows(planned)
    short = tmp_path / "half.csv"
    short.write_text("\n".join(lines[: len(lines) // 2]) + "\n")
    capsys.readouterr()
    assert cli.main(["verify", str(PAPER), str(short), "--json"]) == 1
    out = capsys.readouterr().out
    assert '"kind": "goal"' in out


def test_the_written_program_verifies(planned, capsys):
    code, out = planned(PAPER)
    assert code == 0
    capsys.readouterr()
    assert cli.main(["verify", str(PAPER), str(out / "program.csv")]) == 0


def test_a_program_csv_is_read_only_as_far_as_its_rows_can_need(tmp_path):
    import pytest

    from coordmotion.planner.export import CSV_COLUMNS, MAX_CSV_ROW_BYTES, read_program_csv

    row = ",".join(["0.0"] * len(CSV_COLUMNS)) + "\n"
    csv = tmp_path / "p.csv"
    csv.write_text(",".join(CSV_COLUMNS) + "\n" + row * 3)
    t, joints = read_program_csv(csv, max_rows=3)
    assert t.shape == (3,) and joints.shape == (3, 8)
    # (3 + 1) rows of 512 bytes at most: a file past that is refused unread, whatever it holds
    csv.write_bytes(b"x" * (4 * MAX_CSV_ROW_BYTES + 1))
    with pytest.raises(ValueError, match="larger than 2,048 bytes"):
        read_program_csv(csv, max_rows=3)


def test_a_long_bad_value_in_a_csv_is_echoed_short(tmp_path, capsys):
    from coordmotion.planner.export import CSV_COLUMNS

    csv = tmp_path / "p.csv"
    csv.write_text(",".join(CSV_COLUMNS) + "\n" + ",".join(["y" * 100_000] + ["0"] * 16) + "\n")
    assert cli.main(["verify", str(PAPER), str(csv)]) == 2
    err = capsys.readouterr().err
    assert "row 2, column t: expected a number, got 'yyyy" in err and len(err) < 400
