"""The CSV files of a plan (program.csv, raw.csv) and the reader of a program CSV.

The columns and number format of docs/cell-format.md ("program.csv"): t, both robots' joints,
both TCP poses, the TCP-TCP distance change; a program someone already has is read with the
size bound the cell loader sets, so a huge file is refused rather than read.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from coordmotion.planner.cell import open_bounded, shown_path, shown_text, unreadable
from coordmotion.planner.types import Trajectory

CSV_COLUMNS = (
    "t", "A.jt1", "A.jt2", "A.jt3", "A.jt4", "B.jt1", "B.jt2", "B.jt3", "B.jt4",
    "A.x", "A.y", "A.z", "A.gamma", "B.x", "B.y", "B.z", "B.gamma",
)


def csv_text(traj: Trajectory) -> str:
    """The spec's CSV: header, then one row per sample (s, deg, mm; TCP A in ZA, B in ZB).

    Numbers are written in full (the shortest text that reads back to the same float64): the
    checks take third differences at the sample period, and rounding to 1e-6 deg alone would
    add up to 8e-6 / dt^3 deg/s^3 of jerk (8000 at 1 ms). What is read back is what was checked.
    """
    table = np.column_stack([traj.t, traj.joints, traj.tcp])
    lines = [",".join(CSV_COLUMNS)]
    lines += [",".join(map(repr, row)) for row in table.tolist()]
    return "\n".join(lines) + "\n"


#: Longest CSV row read (bytes): 17 columns of float64 written in full are under 17 * 25 bytes.
MAX_CSV_ROW_BYTES = 512


def read_program_csv(path: str | Path, max_rows: int) -> tuple[np.ndarray, np.ndarray]:
    """Times (N,) and joints (N, 8) of a program CSV in the spec's columns, at most ``max_rows``
    rows (the file is refused, unread, beyond what that many rows can need).

    Raises ValueError with the file, the row (1 = the header) and the column for any problem.
    """
    shown = shown_path(path)
    try:
        raw = open_bounded(path, (max_rows + 1) * MAX_CSV_ROW_BYTES,
                           f"a program CSV of at most {max_rows:,} rows")
        # utf-8-sig: a byte-order mark (spreadsheets write one) is accepted, as in cells
        lines = raw.decode("utf-8-sig").splitlines()
    except UnicodeDecodeError as exc:
        raise ValueError(f"{shown}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise ValueError(unreadable(exc, shown, "a program CSV")) from None
    path = shown
    header = [h.strip() for h in lines[0].split(",")] if lines else []
    if tuple(header[:9]) != CSV_COLUMNS[:9]:
        raise ValueError(f"{path}: row 1: expected the header {','.join(CSV_COLUMNS)}, got '{shown_text(','.join(header))}'")
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        fields = line.split(",")
        if len(fields) != len(header):  # ragged: a row lost or gained a value
            raise ValueError(f"{path}: row {number}: expected {len(header)} comma-separated values "
                             f"like the header, got {len(fields)}")
        values = []
        for column, text in zip(CSV_COLUMNS[:9], fields[:9]):
            try:
                value = float(text)
            except ValueError:
                raise ValueError(f"{path}: row {number}, column {column}: expected a number, got '{shown_text(text.strip())}'") from None
            if not np.isfinite(value):
                raise ValueError(f"{path}: row {number}, column {column}: expected a finite number, got '{shown_text(text.strip())}'")
            values.append(value)
        rows.append(values)
    if not rows:
        raise ValueError(f"{path}: expected at least one row of numbers after the header")
    data = np.array(rows, dtype=np.float64)
    return data[:, 0], data[:, 1:9]
