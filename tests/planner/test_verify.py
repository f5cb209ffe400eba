"""cli.py verify on programs that are wrong at their ends (every row fine, the task not done), and
on CSVs that are hostile as files: bounded by bytes and lines before parsing, another period."""

from __future__ import annotations

import pytest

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


# --- a CSV bounded by bytes and lines before parsing; another period is exit 2 ----------------


def _header() -> str:
    from coordmotion.planner.export import CSV_COLUMNS

    return ",".join(CSV_COLUMNS) + "\n"


def test_a_csv_over_its_byte_bound_is_refused_by_its_size_unread(tmp_path):
    import os

    from coordmotion.planner.export import MAX_CSV_ROW_BYTES, read_program_csv

    csv = tmp_path / "sparse.csv"
    with open(csv, "wb") as f:  # 1 GB of holes: nothing on disk, and nothing may be read
        f.truncate(1 << 30)
    limit = 4 * MAX_CSV_ROW_BYTES
    with pytest.raises(ValueError, match=f"larger than {limit:,} bytes \\({1 << 30:,}\\)"):
        read_program_csv(csv, max_rows=3)
    assert os.stat(csv).st_blocks == 0  # still all holes


@pytest.mark.parametrize("body", ["\n" * 10, "0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0\n" * 10, "\r" * 10],
                         ids=["blank-lines", "short-rows", "carriage-returns"])
def test_a_csv_of_more_lines_than_rows_is_refused_before_a_line_is_split(tmp_path, body):
    from coordmotion.planner.export import read_program_csv

    csv = tmp_path / "p.csv"
    csv.write_text(_header() + body, newline="")  # 11 line ends: more than 3 rows and the header
    with pytest.raises(ValueError, match="more than 4 lines \\(11 line ends\\)"):
        read_program_csv(csv, max_rows=3)


def test_blank_lines_within_the_bound_are_skipped(tmp_path):
    from coordmotion.planner.export import read_program_csv

    csv = tmp_path / "p.csv"
    row = ",".join(["1.5"] * 17) + "\n"
    csv.write_text(_header() + "\n" + row + "\r\n" + row.replace("\n", "\r\n"), newline="")
    t, joints = read_program_csv(csv, max_rows=5)
    assert list(t) == [1.5, 1.5] and joints.shape == (2, 8) and (joints == 1.5).all()


def test_a_csv_at_another_period_than_the_cell_is_exit_2_naming_both(tmp_path, capsys, planned):
    from tests.helpers import FIXTURES

    slow = FIXTURES / "good" / "slow_pair.toml"  # sample_time 0.01 s
    code, out = planned(slow, repair=False)
    assert code == 0
    lines = (out / "program.csv").read_text(encoding="utf-8").splitlines()
    every_4th = tmp_path / "at_40ms.csv"  # the same program, one row in 4: rows 0.04 s apart
    every_4th.write_text("\n".join([lines[0]] + lines[1::4]) + "\n", encoding="utf-8")
    capsys.readouterr()
    assert cli.main(["verify", str(slow), str(every_4th)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""  # no figure computed at the wrong period
    assert captured.err == (f"error: {every_4th}: its rows are 0.04 s apart (row 3: t = 0.04 s), the cell's "
                            "sample_time is 0.01 s: expected a program at the cell's period; to check this "
                            "program at its own, verify it against a copy of the cell with sample_time = 0.04\n")
