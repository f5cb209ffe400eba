"""Verification of a whole program at its output period, and ``cli.py verify``.

A limit is met when the written program, re-checked at its output period, meets it
(docs/cell-format.md, "Verification"): :func:`verify_program` re-checks joint range, velocity,
acceleration and jerk by the one checker and the TCP-TCP distance, the start and the goals from
FK of the joints. :func:`verify_csv` does the same for a program someone already has.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coordmotion.limits.checks import (PairLimits, Violation, check_program, distance_violation,
                           program_end_violations, sort_violations)
from coordmotion.limits.clearance import clearance_violations
from coordmotion.limits.tolerances import TIME_GRID_TOLERANCE_S
from coordmotion.planner.cell import Cell
from coordmotion.planner.pair import distance_change_of_joints, program_of_joints
from coordmotion.planner.report.json import json_ready, peaks
from coordmotion.planner.report.reasons import reason_text
from coordmotion.planner.types import Trajectory


def verify_program(cell: Cell, program: Trajectory) -> list[Violation]:
    """Re-check a whole program from its joints alone, at its output period.

    Joint range, velocity, acceleration, jerk by the one checker; the TCP-TCP distance, the
    start and the goals from FK of the joints (the program's own TCP columns are not trusted);
    the station clearance (arm-arm, arm-obstacle, part-obstacle) from the joints at every row.
    A program that does not start at the cell's start TCPs is filed as kind "goal" at t = 0
    (``at_start``): it does not connect the task's poses either.
    """
    a, b = cell.robots["A"], cell.robots["B"]
    limits = PairLimits.of(a.limits, b.limits)
    found = check_program(program.joints, limits, cell.sample_time)
    found += distance_violation(distance_change_of_joints(cell, program.joints), cell.distance_tolerance,
                                cell.sample_time)
    ends = program_of_joints(cell, program.joints[[0, -1]]).tcp  # FK of the first and the last row
    for name, cols, robot in (("A", slice(0, 3), a), ("B", slice(4, 7), b)):
        found += program_end_violations(name, ends[0, cols], ends[-1, cols], robot.start[:3], robot.goal,
                                        program.duration_s)
    found += clearance_violations(cell.station, program.joints, cell.sample_time)
    return sort_violations(found)


def merge(*lists: list[Violation]) -> list[Violation]:
    """One violation per (robot, joint, kind, against): the first list's entry wins."""
    seen: dict[tuple, Violation] = {}
    for found in lists:
        for v in found:
            seen.setdefault((v.robot, v.joint, v.kind, v.against), v)
    return sort_violations(list(seen.values()))


@dataclass(frozen=True)
class Verification:
    """The result of :func:`verify_csv`: the program read, what it breaks, what the file lacks."""

    cell: Cell
    program: Trajectory
    violations: list[Violation]
    problems: list[str]  # what is wrong with the file itself (its time column)

    @property
    def go(self) -> bool:
        return not self.violations and not self.problems

    def as_dict(self) -> dict:
        return json_ready({
            "cell": self.cell.name,
            "verdict": "go" if self.go else "no-go",
            "duration_s": self.program.duration_s,
            "violations": [v.as_dict() for v in self.violations],
            "peak": peaks(self.program.joints, self.cell.sample_time),
            "reasons": self.problems + [self._reason(v) for v in self.violations],
        })

    def _reason(self, v: Violation) -> str:
        """A violation in words; a goal missed at the last row names that row: a file that stops
        short is far more often a cut-off CSV than an arm that cannot follow its path."""
        if v.kind != "goal" or v.at_start:
            return reason_text(self.cell, v, self.violations, self.program)
        rows = self.program.joints.shape[0]
        return (f"robot {v.robot}'s program ends {v.peak:.3f} mm from its goal at its last row, row "
                f"{rows + 1} (t = {self.program.duration_s:.3f} s; row 1 is the header): if the CSV "
                "was cut short, write it again in full; else the arm cannot follow the programmed "
                "TCP path to the end (see the other reasons)")

    def text(self) -> str:
        head = "GO" if self.go else "NO-GO"
        lines = [f"{head}  {self.cell.name}: program of {self.program.duration_s:.3f} s "
                 f"({self.program.joints.shape[0]} rows at {self.cell.sample_time:g} s)"]
        lines += [f"  reason: {r}" for r in self.as_dict()["reasons"]]
        return "\n".join(lines)


def ends_inside_a_row(path) -> bool:
    """True when the file's last byte is not a line end: its last row was cut off mid-way
    (every CSV this tool writes ends with one)."""
    with open(path, "rb") as f:
        f.seek(0, 2)
        if f.tell() == 0:
            return False
        f.seek(-1, 2)
        return f.read(1) not in (b"\n", b"\r")


def verify_csv(cell: Cell, t: np.ndarray, joints: np.ndarray, *, cut_off: bool = False) -> Verification:
    """Re-check rows (t, joints) from first principles: limits, distance and goals by FK.
    ``cut_off``: the file ended inside its last row (:func:`ends_inside_a_row`)."""
    dt = cell.sample_time
    expected = np.arange(t.shape[0]) * dt
    problems = []
    if cut_off:
        problems.append(f"row {t.shape[0] + 1}: the file ends inside this row, with no line end after "
                        "it: the CSV looks truncated (its last values may be cut short)")
    off = np.abs(t - expected)
    if off.max() > TIME_GRID_TOLERANCE_S:
        k = int(np.argmax(off > TIME_GRID_TOLERANCE_S))
        problems.append(f"row {k + 1}: t = {t[k]:g} s, expected {expected[k]:g} s "
                        f"(rows at the cell's sample_time {dt:g} s from t = 0)")
    program = program_of_joints(cell, joints)
    return Verification(cell, program, verify_program(cell, program), problems)
