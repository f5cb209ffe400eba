"""Read back and check the AS programs this tool writes (the subset of planner/export/kawasaki.py,
docs/kawasaki-as.md).

A small, strict reader: every line must be one of the forms the writer emits, so anything
else (an edit on the pendant, a truncated file) is reported with its file and line rather than
passed over. :func:`parse` gives the programs of one file (several where files were
concatenated); :func:`check` finds what would be wrong on a controller: a program name used
twice, a name AS cannot take, a signal number outside its range, a joint value outside the
robot's range.

    python -m coordmotion.planner.export.as_parse OUT/A.as OUT/B.as [--cell CELL]

prints every problem and exits 0 (none), 1 (problems) or 2 (a file that cannot be read or is
not in the subset). With ``--cell`` the joint values are checked against that cell's ranges
(robot from each program's header).
"""

from __future__ import annotations

import argparse
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coordmotion.planner.cell import unreadable
from coordmotion.planner.controllers import INPUT_SIGNALS, OUTPUT_SIGNALS

#: The longest AS program name (characters).
AS_NAME_MAX = 15
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_.]*")
_NUM = r"-?\d+(?:\.\d+)?"
_SIX = rf"\(\s*({_NUM})\s*,\s*({_NUM})\s*,\s*({_NUM})\s*,\s*({_NUM})\s*,\s*({_NUM})\s*,\s*({_NUM})\s*\)"
_FORMS = {
    "signal": re.compile(r"SIGNAL (-?\d+)"),
    "swait": re.compile(r"SWAIT (\d+)"),
    "tool": re.compile(rf"TOOL TRANS{_SIX}"),
    "cp": re.compile(r"CP ON"),
    "always": re.compile(rf"(ACCURACY|ACCEL|DECEL|SPEED) ({_NUM}) ALWAYS"),
    "time": re.compile(rf"SPEED ({_NUM}) S"),
    "jmove": re.compile(rf"JMOVE #PPOINT{_SIX}"),
    "break": re.compile(r"BREAK"),
}
_DEPARTURE = re.compile(
    rf"at most JT1 ({_NUM}), JT2 ({_NUM}), JT3 ({_NUM}), JT4 ({_NUM}) deg; TCP ({_NUM}) mm; "
    rf"object length ({_NUM}) mm")
_ROBOT = re.compile(r"\brobot ([AB]) \(")


class AsError(ValueError):
    """A file that is not in the AS subset this tool writes: the message names file and line."""


@dataclass(frozen=True)
class AsMove:
    """One ``JMOVE #PPOINT(...)``: its motion time (s; None for an untimed move) and the six
    joint values (deg) as written."""

    time_s: float | None
    joints_deg: tuple[float, ...]
    line: int


@dataclass(frozen=True)
class AsProgram:
    """One ``.PROGRAM ... .END`` block as read."""

    name: str
    path: str
    line: int  # of its .PROGRAM line
    header: str  # its comment lines before the first instruction, joined with spaces
    moves: tuple[AsMove, ...]
    signals: tuple[tuple[int, int], ...]  # (signal number as written, line)
    waits: tuple[tuple[int, int], ...]  # (input number, line)
    tool: tuple[float, ...] | None

    @property
    def robot(self) -> str | None:
        """The robot the header names ("A" or "B"), None where it names none."""
        m = _ROBOT.search(self.header)
        return m.group(1) if m else None

    @property
    def departure(self) -> tuple[np.ndarray, float, float] | None:
        """The header's stated departure from the program: joints (4,) deg, TCP mm, object mm."""
        m = _DEPARTURE.search(self.header)
        if m is None:
            return None
        values = [float(v) for v in m.groups()]
        return np.array(values[:4]), values[4], values[5]

    def via_table(self) -> tuple[np.ndarray, np.ndarray]:
        """Via times (K,) in s (the first move at 0, then the running sum of the motion times)
        and joint values (K, 4) in deg."""
        times = [0.0] + [m.time_s or 0.0 for m in self.moves[1:]]
        q = np.array([m.joints_deg[:4] for m in self.moves], dtype=np.float64).reshape(-1, 4)
        return np.cumsum(times), q


def parse(text: str, path: str = "<text>") -> list[AsProgram]:
    """Every program in ``text``, in order; raises :class:`AsError` for any line outside the subset."""
    programs: list[AsProgram] = []
    current = None
    for number, raw in enumerate(text.split("\n"), start=1):
        line = raw.rstrip()
        where = f"{path}: line {number}"
        if any(c < " " or c > "~" for c in line):
            raise AsError(f"{where}: expected printable ASCII, got {line!r}")
        if current is None:
            if not line.strip():
                continue
            m = re.fullmatch(r"\.PROGRAM (\S+)\(\)", line)
            if m is None:
                raise AsError(f"{where}: expected '.PROGRAM name()', got {line!r}")
            current = _Open(m.group(1), number)
            continue
        if line == ".END":
            programs.append(current.close(path))
            current = None
            continue
        if line.lstrip().startswith(".PROGRAM"):
            raise AsError(f"{where}: .PROGRAM inside program {current.name!r} (line {current.line}); expected .END first")
        current.add(line, number, where)
    if current is not None:
        raise AsError(f"{path}: program {current.name!r} (line {current.line}) has no .END")
    return programs


class _Open:
    """A program being read."""

    def __init__(self, name: str, line: int):
        self.name, self.line = name, line
        self.header: list[str] = []
        self.moves: list[AsMove] = []
        self.signals: list[tuple[int, int]] = []
        self.waits: list[tuple[int, int]] = []
        self.tool = None
        self.time = None
        self.started = False

    def add(self, line: str, number: int, where: str) -> None:
        body, _, comment = line.partition(";")
        body = body.strip()
        if not body:
            if not self.started and comment.strip():
                self.header.append(comment.strip())
            return
        self.started = True
        for kind, form in _FORMS.items():
            m = form.fullmatch(body)
            if m is not None:
                break
        else:
            raise AsError(f"{where}: not an instruction this tool writes: {body!r}")
        if kind == "signal":
            self.signals.append((int(m.group(1)), number))
        elif kind == "swait":
            self.waits.append((int(m.group(1)), number))
        elif kind == "tool":
            self.tool = tuple(float(v) for v in m.groups())
        elif kind == "time":
            self.time = float(m.group(1))
        elif kind == "jmove":
            self.moves.append(AsMove(self.time, tuple(float(v) for v in m.groups()), number))
            self.time = None  # SPEED without ALWAYS holds for the next motion only

    def close(self, path: str) -> AsProgram:
        return AsProgram(self.name, path, self.line, " ".join(self.header), tuple(self.moves),
                         tuple(self.signals), tuple(self.waits), self.tool)


def check(programs: list[AsProgram], ranges: dict[str, tuple[np.ndarray, np.ndarray]] | None = None) -> list[str]:
    """Problems of ``programs`` as loaded together on one controller, one message each.

    ``ranges`` maps a robot name to its joint range (position_min, position_max), (4,) deg
    each; a program is checked against the range of the robot its header names.
    """
    problems = []
    seen: dict[str, AsProgram] = {}
    for p in programs:
        at = f"{p.path}: line {p.line}"
        if p.name in seen:
            first = seen[p.name]
            problems.append(f"{at}: program name {p.name!r} also in {first.path} line {first.line}: "
                            "loading both overwrites one")
        seen.setdefault(p.name, p)
        if len(p.name) > AS_NAME_MAX or not _NAME.fullmatch(p.name):
            problems.append(f"{at}: program name {p.name!r}: expected a letter, then letters, digits, "
                            f"'_' or '.', at most {AS_NAME_MAX} characters")
        for value, line in p.signals:
            if abs(value) not in OUTPUT_SIGNALS:
                problems.append(f"{p.path}: line {line}: SIGNAL {value}: expected an output from "
                                f"{OUTPUT_SIGNALS[0]} to {OUTPUT_SIGNALS[-1]} (or its negative)")
        for value, line in p.waits:
            if value not in INPUT_SIGNALS:
                problems.append(f"{p.path}: line {line}: SWAIT {value}: expected an input from "
                                f"{INPUT_SIGNALS[0]} to {INPUT_SIGNALS[-1]}")
        if not p.moves:
            problems.append(f"{at}: program {p.name!r} has no JMOVE")
        robot_range = (ranges or {}).get(p.robot) if p.robot else None
        for move in p.moves:
            if any(v != 0.0 for v in move.joints_deg[4:]):
                problems.append(f"{p.path}: line {move.line}: JT5, JT6 of a four-axis robot: expected 0, "
                                f"got {move.joints_deg[4]:g}, {move.joints_deg[5]:g}")
            if robot_range is None:
                continue
            low, high = robot_range
            for j in range(4):
                v = move.joints_deg[j]
                if not low[j] <= v <= high[j]:
                    problems.append(f"{p.path}: line {move.line}: JT{j + 1} = {v:g} deg: expected "
                                    f"robot {p.robot}'s range {low[j]:g} .. {high[j]:g} deg")
    return problems


def main(argv: list[str] | None = None) -> int:
    """Check AS files as loaded together on one controller; see the module docstring."""
    args = argparse.ArgumentParser(prog="python -m coordmotion.planner.export.as_parse", description=__doc__.splitlines()[0])
    args.add_argument("files", nargs="+", help="AS files written by 'plan' (A.as, B.as, ...)")
    args.add_argument("--cell", help="cell file whose joint ranges the values must keep")
    opts = args.parse_args(argv)
    try:
        ranges = None
        if opts.cell:
            from coordmotion.planner.cell import CellError, load_cell

            try:
                cell = load_cell(opts.cell)
            except CellError as exc:
                raise AsError(str(exc)) from None
            ranges = {n: (r.limits.position_min, r.limits.position_max) for n, r in cell.robots.items()}
        programs = []
        for name in opts.files:
            programs += parse(_read(name), name)
    except AsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    problems = check(programs, ranges)
    for problem in problems:
        print(problem)
    if not problems:
        print(f"ok: {len(programs)} programs in {len(opts.files)} files, no duplicate name, signals"
              f"{' and joint values' if ranges else ''} in range")
    return 1 if problems else 0


def _read(name: str) -> str:
    try:
        return Path(name).read_bytes().decode("ascii")
    except UnicodeDecodeError as exc:
        raise AsError(f"{name}: not ASCII text (byte {exc.start}); expected an AS program") from None
    except OSError as exc:
        raise AsError(unreadable(exc, name, "an AS program (.as)")) from None


if __name__ == "__main__":
    sys.exit(main())
