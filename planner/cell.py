"""Load and validate a cell file (TOML, the contract of docs/cell-format.md) -> Cell.

Every mistake is a :class:`CellError` whose message names the file, the key path
(``robots.B.limits.velocity``) and what was expected, with a close-match suggestion for a
misspelt key. Nothing else escapes from :func:`load_cell` for a bad file.
"""

from __future__ import annotations

import difflib
import math
import os
import stat
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coordmotion.limits.tolerances import (DISTANCE_SETTLED_MM, GOAL_REACHED_MM, LIMIT_RELATIVE_SLACK, MAX_DENSE_SAMPLES, MAX_PATH_STEP_MM,
                               MIN_START_DISTANCE_MM, STEP_COUNT_SLACK)
from coordmotion.planner.controllers import (DEFAULT_CONTROLLERS, DEFAULT_HANDSHAKE, HANDSHAKE_KEYS, PAYLOAD_KEYS,
                                 Controllers, Handshake, Payload, Tool)
from coordmotion.limits.clearance import ArmPlacement, Obstacle, PartBox, Station
from coordmotion.limits.geometry import BODIES, NOMINAL_ZD130S, ArmGeometry, base2za_of
from coordmotion.limits.models import LIMIT_KEYS, MODELS, SOURCE_CELL, JointLimits, RobotModel

ROBOT_NAMES = ("A", "B")
#: Most samples a run may take (max_duration / sample_time): 1e7 rows of 17 float64 columns are
#: 1.4 GB; the defaults (600 s at 1e-4 s) stay well inside.
MAX_SAMPLES = 1e7
#: Largest cell file read (bytes): a cell is a few hundred bytes; a larger file is not a cell.
MAX_CELL_BYTES = 1_000_000
#: Longest name and model (characters): a name is a label on plots and in AS programs.
MAX_NAME_CHARS, MAX_MODEL_CHARS = 200, 64
#: Longest value echoed in a message (characters): a 1 MB string must not give a 1 MB line.
ECHO_CHARS = 60
#: Memory per row, bytes, measured as the growth from validation on (VmPeak and peak RSS;
#: docs/input-bounds.md, tests/planner/test_memory_cap.py): what a run holds per row of the raw
#: motion and of the program (the generator's rows, IK, checks, the repair's path and timing:
#: 193..282 B of address space and up to 413 B resident measured), what writing the files adds
#: per row of the longer of the two (raw.csv, program.csv, the AS programs and the plots:
#: 1.5..2.0 KB measured), each with a margin; and a point of the densified repair path.
BYTES_PER_ROW_HELD, BYTES_PER_ROW_WRITTEN, BYTES_PER_DENSE_POINT = 450, 2_100, 8_000
#: The estimated program is the longer of the joint limits' shortest program times
#: PROGRAM_LIMITS_SLACK (one joint at a time, it is short of the program where the joints' peaks
#: fall at different places: 1.2 times on the paper cell at 1 deg/s) and the raw motion times
#: PROGRAM_MOTION_SLACK (the pace cap keeps the program near it).
PROGRAM_LIMITS_SLACK, PROGRAM_MOTION_SLACK = 1.5, 1.05
#: Memory per row of a program CSV that ``verify`` reads (its rows, FK and checks), bytes: the
#: bound of most_rows().
BYTES_PER_SAMPLE = 2_500
#: Computing time per raw sample and per densified point, s (measured, on one core).
SECONDS_PER_SAMPLE, SECONDS_PER_DENSE_POINT = 6e-6, 1e-4
#: Most memory (bytes) and time (s) a cell may ask for; memory also at most half of what the
#: machine has free, since other work shares it.
MEMORY_BUDGET_BYTES, TIME_BUDGET_S = 4 * 2**30, 60.0
#: Most TCP motion per sample (speed * sample_time, mm): the generator measures the TCP-TCP
#: distance once per cycle, and a path coarser than this is densified to 1 mm steps before IK,
#: multiplying the repair's work by the step in mm.
MAX_STEP_PER_SAMPLE_MM = 200.0
#: The contract's default clearance between bodies (mm, docs/cell-format.md 1.1.6).
DEFAULT_CLEARANCE_MM = 50.0
#: Largest clearance, part size and capsule radius (mm): a 10 m body is no robot cell's.
MAX_STATION_MM = 1e4
#: Most obstacles in a cell: each adds three pairs to every sample's distances.
MAX_OBSTACLES = 100


class CellError(ValueError):
    """A cell file that does not follow the contract: the message says where and what."""


@dataclass(frozen=True)
class RobotTask:
    """One robot's part of a cell. Poses in its task frame, mm and deg."""

    name: str
    model: RobotModel
    task_in_base: np.ndarray  # (4,) X, Y, Z [mm], gamma [deg] of the task frame in the base frame
    start: np.ndarray  # (4,) TCP x, y, z [mm], gamma [deg] in the task frame
    goal: np.ndarray  # (3,) TCP x, y, z [mm] in the task frame
    goal_gamma: float | None  # deg; informational (orientation follows the TCP line)
    speed: float  # programmed TCP speed V^P, mm/s
    gain: float  # corrector gain k, 1/s
    integral_time: float  # corrector doubling (integral) time T, s
    limits: JointLimits
    tool: Tool | None = None  # the controller's TOOL (AS programs only)
    payload: Payload | None = None  # mass and centre of gravity (AS program header only)
    geometry: ArmGeometry = NOMINAL_ZD130S  # capsule radii of its bodies, mm (station clearance)


@dataclass(frozen=True)
class Cell:
    """A validated cell: two robots carrying one object, and how to sample their motion."""

    name: str
    path: str
    sample_time: float  # s
    distance_tolerance: float  # mm
    max_duration: float  # s
    b_in_a: np.ndarray  # (3,) origin of task frame ZB in ZA, mm
    robots: dict[str, RobotTask]
    controllers: Controllers = DEFAULT_CONTROLLERS  # start-handshake signals of both controllers
    clearance: float = DEFAULT_CLEARANCE_MM  # least allowed distance between bodies, mm
    part: PartBox | None = None  # the carried part's cross-section, or None: not checked
    obstacles: tuple[Obstacle, ...] = ()  # axis-aligned boxes in ZA

    @property
    def station(self) -> Station:
        """What the clearance is checked against: both arms placed in ZA, the part, the obstacles."""
        a, b = self.robots["A"], self.robots["B"]
        return Station(ArmPlacement(a.model.links, a.geometry, base2za_of(a.task_in_base)),
                       ArmPlacement(b.model.links, b.geometry, base2za_of(b.task_in_base, self.b_in_a)),
                       self.obstacles, self.part, self.clearance)

    @property
    def initial_distance_mm(self) -> float:
        """The TCP-TCP distance at the start, in ZA: the carried object's length l0 (mm)."""
        a, b = self.robots["A"], self.robots["B"]
        return float(np.linalg.norm(b.start[:3] + self.b_in_a - a.start[:3]))


# The schema: key -> (kind, default). Kinds: "number", "string", "vector:N", "vector:3|4".
_TOP = {
    "name": ("string", None),
    "sample_time": ("number", 0.001),
    "distance_tolerance": ("number", 2.0),
    "max_duration": ("number", 600.0),
    "frames": ("table", None),
    "robots": ("table", None),
    "controllers": ("own", None),  # validated by planner.controllers
    "clearance": ("number", DEFAULT_CLEARANCE_MM),
    "part": ("own", None),  # validated by _part
    "obstacles": ("own", None),  # validated by _obstacles
}
_FRAMES = {"b_in_a": ("vector:3", None)}
_ROBOT = {
    "model": ("string", None),
    "task_frame": ("vector:4", None),
    "start": ("vector:4", None),
    "goal": ("vector:3|4", None),
    "speed": ("number", None),
    "gain": ("number", None),
    "integral_time": ("number", None),
    "limits": ("table", None),
    "tool": ("own", None),  # validated by planner.controllers
    "payload": ("own", None),
    "geometry": ("own", None),  # validated by _geometry
}
_LIMITS = {key: ("vector:4", None) for key in LIMIT_KEYS}

_RANGES = {  # key -> (low, high, low inclusive, what it means); why: docs/input-bounds.md
    "sample_time": (1e-4, 0.1, True, "s"),
    "distance_tolerance": (0.0, 1e4, False, "mm"),
    "max_duration": (0.0, math.inf, False, "s"),  # bounded by MAX_SAMPLES * sample_time
    "speed": (0.0, 1e4, False, "mm/s"),
    "gain": (0.0, 1e4, True, "1/s"),
    "integral_time": (1e-4, 1e6, True, "s"),  # from the shortest sample period: k / T stays finite
    "clearance": (0.0, MAX_STATION_MM, True, "mm"),
}
#: Largest |value| of each vector's elements: positions (mm) within a 100 m cell, angles within
#: a few dozen turns, joint limits far beyond any arm; (position bound, angle bound or None).
_VECTOR_BOUNDS = {
    "task_frame": (5e4, 1e4), "start": (5e4, 1e4), "goal": (5e4, 1e4), "b_in_a": (5e4, None),
    "position_min": (1e4, None), "position_max": (1e4, None),
    "velocity": (1e6, None), "acceleration": (1e8, None), "jerk": (1e12, None),
}
_RATE_KEYS = ("velocity", "acceleration", "jerk")  # positive: checked in _robot
#: Smallest rate limit per joint (deg/s, deg/s^2, deg/s^3), docs/input-bounds.md: a hundred to a
#: thousand times below any industrial arm's (the slowest heavy axes run some 10 deg/s, 50 deg/s^2
#: and 1e3 deg/s^3), so a deliberately slow program is still allowed, while 1 deg moved from rest
#: to rest at these floors alone takes 10 s, 6.3 s (2 sqrt(1 / 0.1)) and 3.2 s ((32 / 1)^(1/3)): a
#: program of a few hundred degrees fits the 1e7-sample cap at every period up to 1 ms, and no
#: tiny or denormal limit reaches the timing (5e-324 made acc / jerk infinite there).
RATE_MINIMUMS = {"velocity": 0.1, "acceleration": 0.1, "jerk": 1.0}
#: The controller TOOL (robots.X.tool): |x|, |y|, |z| at most this (mm), a tool longer than the
#: arm's reach is no tool; |o|, |a|, |t| at most TOOL_ANGLE_DEG (one turn either way).
TOOL_OFFSET_MM, TOOL_ANGLE_DEG = 1e4, 360.0
#: The payload ([robots.X.payload]): mass > 0 and at most this (kg), ten times the heaviest
#: payload of any palletizer (the ZD130S carries 130 kg); the centre of gravity within
#: TOOL_OFFSET_MM of the flange on each axis. Both are written into the AS program header.
MAX_PAYLOAD_KG = 1e4
_VECTOR_UNIT = {"task_frame": "mm", "start": "mm", "goal": "mm", "b_in_a": "mm", "position_min": "deg",
                "position_max": "deg", "velocity": "deg/s", "acceleration": "deg/s^2", "jerk": "deg/s^3"}
_UNITS = {
    "task_frame": "X, Y, Z in mm and gamma in deg",
    "start": "x, y, z in mm and gamma in deg",
    "goal": "x, y, z in mm, optionally gamma in deg",
    "b_in_a": "x, y, z in mm",
    "position_min": "deg, one per joint JT1..JT4",
    "position_max": "deg, one per joint JT1..JT4",
    "velocity": "deg/s, one per joint JT1..JT4",
    "acceleration": "deg/s^2, one per joint JT1..JT4",
    "jerk": "deg/s^3, one per joint JT1..JT4",
}


class _Reader:
    """Checks one parsed TOML document key by key; every error names file and key path."""

    def __init__(self, path: str):
        self.path = path

    def fail(self, key: str, message: str) -> CellError:
        where = f"{self.path}: {key}: " if key else f"{self.path}: "
        return CellError(where + message)

    def table(self, data: object, key: str, schema: dict, required: tuple[str, ...]) -> dict:
        if not isinstance(data, dict):
            raise self.fail(key, f"expected a table, got {_describe(data)}")
        for name in data:
            if name not in schema:
                raise self.fail(_join(key, name), "unknown key" + _suggest(name, schema))
        for name in required:
            if name not in data:
                raise self.fail(_join(key, name), f"missing; expected {_expected(name, schema)}")
        out = {}
        for name, (kind, default) in schema.items():
            if name not in data:
                out[name] = default
                continue
            out[name] = self.value(data[name], _join(key, name), kind, name)
        return out

    def value(self, raw: object, key: str, kind: str, name: str):
        if kind == "own":  # a key whose own module validates it
            return raw
        if kind == "table":
            if not isinstance(raw, dict):
                raise self.fail(key, f"expected a table, got {_describe(raw)}")
            return raw
        if kind == "string":
            if not isinstance(raw, str) or not raw.strip():
                raise self.fail(key, f"expected a non-empty string, got {_describe(raw)}")
            longest = MAX_MODEL_CHARS if name == "model" else MAX_NAME_CHARS
            if len(raw) > longest:
                raise self.fail(key, f"expected at most {longest} characters, got {len(raw)} ({shown_text(raw)})")
            return raw
        if kind == "number":
            value = self.number(raw, key)
            if name in _RANGES:
                low, high, inclusive, unit = _RANGES[name]
                if value < low or (value == low and not inclusive) or value > high:
                    raise self.fail(key, f"expected {_range_text(low, high, inclusive, unit)}, got {_shown_number(raw)}")
            return value
        counts = [int(c) for c in kind.split(":")[1].split("|")]
        if not isinstance(raw, list):
            raise self.fail(key, f"expected a list of {_count_text(counts)} numbers ({_UNITS[name]}), got {_describe(raw)}")
        if len(raw) not in counts:
            raise self.fail(key, f"expected {_count_text(counts)} numbers ({_UNITS[name]}), got {len(raw)}")
        values = np.array([self.number(v, f"{key}[{i}]") for i, v in enumerate(raw)], dtype=np.float64)
        bound, angle_bound = _VECTOR_BOUNDS[name]
        for i, v in enumerate(values):
            angle = i == 3 and angle_bound is not None
            limit, unit = (angle_bound, "deg") if angle else (bound, _VECTOR_UNIT[name])
            if name in _RATE_KEYS:  # v <= 0 is named for the whole list in _robot
                floor = RATE_MINIMUMS[name]
                if v > limit or 0.0 < v < floor:
                    raise self.fail(f"{key}[{i}]", f"expected a number from {floor:g} to {limit:g} {unit} "
                                    f"(a real arm's limit; docs/input-bounds.md), got {_shown_number(raw[i])}")
            elif abs(v) > limit:
                raise self.fail(f"{key}[{i}]", f"expected a number from {-limit:g} to {limit:g} {unit}, "
                                f"got {_shown_number(raw[i])}")
        return values

    def number(self, raw: object, key: str) -> float:
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise self.fail(key, f"expected a number, got {_describe(raw)}")
        try:
            value = float(raw)
        except OverflowError:  # a TOML integer beyond float range (10**400)
            raise self.fail(key, f"expected a finite number, got an integer of {len(str(abs(raw)))} digits") from None
        if not math.isfinite(value):
            raise self.fail(key, f"expected a finite number, got {raw!r}")
        return value


def wrap_words(text: str, width: int) -> list[str]:
    """``text`` in lines of at most ``width`` characters, broken between words (a longer word
    stands on its own line); one empty line for an empty text. For the AS comments and the
    figures' notes."""
    lines, line = [], ""
    for word in text.split():
        if line and len(line) + 1 + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}" if line else word
    return lines + [line]


def shown_text(text: object, limit: int = ECHO_CHARS) -> str:
    """``text`` fit for a one-line message: control characters and undecodable bytes of a path
    escaped (\\n, \\x1b, \\udcff), at most ``limit`` characters shown."""
    text = str(text)
    if len(text) > limit:
        return _escaped(text[:limit]) + f"... ({len(text)} characters)"
    return _escaped(text)


def _escaped(text: str) -> str:
    if text.isprintable():
        return text.encode("utf-8", "backslashreplace").decode("utf-8")
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)\
        .encode("utf-8", "backslashreplace").decode("utf-8")


def shown_path(path: object) -> str:
    """A path for a message or an output file: undecodable bytes and control characters escaped."""
    return shown_text(os.fspath(path) if isinstance(path, os.PathLike) else path, limit=4096)


def _shown_number(raw: object) -> str:
    if isinstance(raw, int) and abs(raw) >= 10**17:
        return f"{float(raw):.6g}"
    return f"{raw!r}"


def unreadable(exc: OSError, shown: str, what: str) -> str:
    """The message for a file that cannot be read (``exc`` from opening or reading it): missing,
    a folder, or the operating system's reason; ``what`` is what the file was expected to be."""
    if isinstance(exc, FileNotFoundError):
        return f"{shown}: no such file; expected {what}"
    if isinstance(exc, IsADirectoryError):
        return f"{shown}: is a folder, expected {what}"
    return f"{shown}: cannot read ({exc.strerror})"


def open_bounded(path: str | Path, limit: int, what: str) -> bytes:
    """The bytes of the regular file at ``path``, at most ``limit`` of them: a device, a FIFO or
    a folder is refused before any read (O_NONBLOCK: a FIFO without a writer does not block).

    Raises OSError subclasses for a missing file; ValueError (with the path) for the rest.
    """
    shown = shown_path(path)
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise IsADirectoryError(21, "Is a directory", str(path))
        if not stat.S_ISREG(mode):
            kind = ("a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else
                    "a FIFO (named pipe)" if stat.S_ISFIFO(mode) else "a special file")
            raise ValueError(f"{shown}: is {kind}, not a regular file; expected {what}")
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(fd, min(1 << 20, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > limit:
            raise ValueError(f"{shown}: larger than {limit:,} bytes; expected {what}")
        return b"".join(chunks)
    finally:
        os.close(fd)


def load_cell(path: str | Path, *, files: bool = False) -> Cell:
    """Read and validate the cell file at ``path``; raise :class:`CellError` on any mistake.
    ``files``: the cell is planned into output files (``plan``), which the work estimate counts."""
    path = Path(path)
    shown = shown_path(path)
    try:
        # utf-8-sig: a byte-order mark (Windows editors) is not a mistake worth an error.
        text = open_bounded(path, MAX_CELL_BYTES, "a cell file (.toml)").decode("utf-8-sig")
    except ValueError as exc:
        if not isinstance(exc, UnicodeDecodeError):
            raise CellError(str(exc)) from None
        line = exc.object[: exc.start].count(b"\n") + 1
        raise CellError(f"{shown}: not UTF-8 text ({exc.reason} at byte {exc.start}, line {line}); "
                        "expected a UTF-8 TOML file") from None
    except OSError as exc:
        raise CellError(unreadable(exc, shown, "a cell file (.toml)")) from None
    if not text.strip():
        raise CellError(f"{shown}: the file is empty; expected a cell: [frames] with b_in_a, [robots.A] and [robots.B]")
    try:
        data = tomllib.loads(text)
        cell = parse_cell(data, shown, default_name=shown_text(path.stem, limit=MAX_NAME_CHARS))
    except tomllib.TOMLDecodeError as exc:
        raise CellError(f"{shown}: not valid TOML: {exc}") from None
    except RecursionError:  # tomllib parses nested arrays and tables recursively
        raise CellError(f"{shown}: values nested too deeply; expected a cell (lists of numbers, "
                        "tables two or three levels deep)") from None
    check_work(cell, files)
    return cell


def parse_cell(data: dict, path: str, default_name: str) -> Cell:
    """Validate an already parsed TOML document (see :func:`load_cell`)."""
    reader = _Reader(path)
    top = reader.table(data, "", _TOP, required=("frames", "robots"))
    frames = reader.table(top["frames"], "frames", _FRAMES, required=("b_in_a",))
    robots_raw = top["robots"]
    for name in robots_raw:
        if name not in ROBOT_NAMES:
            close = _suggest(name, ROBOT_NAMES)
            hint = close if "did you mean" in close else ""
            raise reader.fail(_join("robots", name), "unknown robot; expected exactly two robots, A and B" + hint)
    for name in ROBOT_NAMES:
        if name not in robots_raw:
            raise reader.fail(f"robots.{name}", "missing; expected exactly two robots, A and B")
    samples = top["max_duration"] / top["sample_time"]
    if samples > MAX_SAMPLES * (1.0 + 1e-9):  # round-off of the division is not an error
        raise reader.fail(
            "max_duration",
            f"expected at most {MAX_SAMPLES:.0e} samples of motion (max_duration / sample_time), got "
            f"{top['max_duration']!r} s / {top['sample_time']!r} s = {samples:,.0f} samples; lower max_duration "
            f"to {MAX_SAMPLES * top['sample_time']:g} s or less",
        )
    robots = {name: _robot(reader, robots_raw[name], f"robots.{name}", name) for name in ROBOT_NAMES}
    b_in_a = frames["b_in_a"]
    a_start = robots["A"].start[:3]
    b_start = robots["B"].start[:3] + b_in_a
    gap = float(np.linalg.norm(b_start - a_start))
    if gap < MIN_START_DISTANCE_MM:
        raise reader.fail(
            "robots.B.start",
            f"the two start TCPs coincide (they are {gap:.3g} mm apart in ZA, with frames.b_in_a); "
            f"expected at least {MIN_START_DISTANCE_MM} mm between them",
        )
    a_goal, b_goal = robots["A"].goal, robots["B"].goal + b_in_a
    goal_gap = float(np.linalg.norm(b_goal - a_goal))
    # the slack: float round-off of two norms, not a tolerance of its own
    if abs(goal_gap - gap) > top["distance_tolerance"] + LIMIT_RELATIVE_SLACK * max(gap, goal_gap):
        # the object is rigid: the generator cannot end with both TCPs at goals that need another
        # length, and would only run to max_duration (the paper's distance is l0 throughout)
        raise reader.fail(
            "robots.B.goal",
            f"the goals are {goal_gap:.3f} mm apart (TCP-TCP in ZA, with frames.b_in_a), the starts "
            f"{gap:.3f} mm: they differ by {goal_gap - gap:+.3f} mm, more than distance_tolerance = "
            f"{top['distance_tolerance']:g} mm; the carried object is rigid: move a goal so that "
            "both distances match",
        )
    return Cell(
        # control characters escaped once, here: plots, AS comments, XML and messages see text
        name=_escaped(top["name"]) if top["name"] is not None else default_name,
        path=path,
        sample_time=top["sample_time"],
        distance_tolerance=top["distance_tolerance"],
        max_duration=top["max_duration"],
        b_in_a=b_in_a,
        robots=robots,
        controllers=parse_controllers(top["controllers"], path),
        clearance=top["clearance"],
        part=_part(reader, top["part"]),
        obstacles=_obstacles(reader, top["obstacles"]),
    )


def _robot(reader: _Reader, raw: object, key: str, name: str) -> RobotTask:
    required = ("model", "task_frame", "start", "goal", "speed", "gain", "integral_time")
    values = reader.table(raw, key, _ROBOT, required=required)
    model_name = values["model"]
    if model_name not in MODELS:
        raise reader.fail(f"{key}.model", f"unknown robot model '{shown_text(model_name)}'" + _suggest(model_name, sorted(MODELS)))
    model = MODELS[model_name]
    limits = model.default_limits
    if values["limits"] is not None:
        overrides = reader.table(values["limits"], f"{key}.limits", _LIMITS, required=())
        overrides = {k: v for k, v in overrides.items() if v is not None}
        for limit_key in _RATE_KEYS:
            if limit_key in overrides and (overrides[limit_key] <= 0.0).any():
                raise reader.fail(f"{key}.limits.{limit_key}", f"expected positive numbers ({_UNITS[limit_key]}), got {_listed(overrides[limit_key])}")
        limits = limits.with_overrides(overrides)
    low, high = limits.position_min, limits.position_max
    bad = np.flatnonzero(low >= high)
    if bad.size:
        j = int(bad[0])
        # Name the key the cell file set: a too-low position_max alone is the file's mistake.
        culprit = "position_max" if limits.sources.get("position_min") != SOURCE_CELL else "position_min"
        raise reader.fail(
            f"{key}.limits.{culprit}",
            f"expected position_min < position_max for every joint; JT{j + 1} has {low[j]:g} >= {high[j]:g} deg",
        )
    goal = values["goal"]
    return RobotTask(
        name=name,
        model=model,
        task_in_base=values["task_frame"],
        start=values["start"],
        goal=goal[:3].copy(),
        goal_gamma=float(goal[3]) if goal.shape[0] == 4 else None,
        speed=values["speed"],
        gain=values["gain"],
        integral_time=values["integral_time"],
        limits=limits,
        tool=parse_tool(values["tool"], reader.path, f"{key}.tool"),
        payload=parse_payload(values["payload"], reader.path, f"{key}.payload"),
        geometry=_geometry(reader, values["geometry"], f"{key}.geometry"),
    )


# --- the station's keys: clearance, [part], [[obstacles]], [robots.X.geometry] (limits.clearance) ---

def _size(reader: _Reader, raw: object, key: str, what: str) -> float:
    """A length > 0 and at most MAX_STATION_MM (mm)."""
    value = reader.number(raw, key)
    if not 0.0 < value <= MAX_STATION_MM:
        raise reader.fail(key, f"expected {what} > 0 mm and at most {MAX_STATION_MM:g} mm, got {_shown_number(raw)}")
    return value


def _keys_of(reader: _Reader, raw: object, key: str, names, what: str) -> dict:
    """``raw`` as a table of only ``names`` (each one missing is named)."""
    if not isinstance(raw, dict):
        raise reader.fail(key, f"expected a table with {what}, got {_describe(raw)}")
    for name in raw:
        if name not in names:
            raise reader.fail(_join(key, name), "unknown key" + _suggest(name, names))
    return raw


def _part(reader: _Reader, raw: object) -> PartBox | None:
    if raw is None:
        return None
    values = _keys_of(reader, raw, "part", ("width", "height"), "width and height (mm)")
    for name in ("width", "height"):
        if name not in values:
            raise reader.fail(f"part.{name}", "missing; expected a number > 0 mm")
    return PartBox(_size(reader, values["width"], "part.width", "a width"),
                   _size(reader, values["height"], "part.height", "a height"))


def _obstacles(reader: _Reader, raw: object) -> tuple[Obstacle, ...]:
    if raw is None:
        return ()
    what = "name (a string), min and max (x, y, z in mm, task frame ZA)"
    if not isinstance(raw, list):
        raise reader.fail("obstacles", f"expected an array of tables ([[obstacles]]) with {what}, got {_describe(raw)}")
    if len(raw) > MAX_OBSTACLES:
        raise reader.fail("obstacles", f"expected at most {MAX_OBSTACLES} obstacles, got {len(raw)}")
    out, seen = [], set()
    for i, entry in enumerate(raw):
        key = f"obstacles[{i}]"
        values = _keys_of(reader, entry, key, ("name", "min", "max"), what)
        for name in ("name", "min", "max"):
            if name not in values:
                expected = "a string" if name == "name" else "a list of 3 numbers (x, y, z in mm, task frame ZA)"
                raise reader.fail(f"{key}.{name}", f"missing; expected {expected}")
        name = reader.value(values["name"], f"{key}.name", "string", "name")
        if name in seen:
            raise reader.fail(f"{key}.name", f"expected a name no other obstacle has, got '{shown_text(name)}' again")
        seen.add(name)
        lo = reader.value(values["min"], f"{key}.min", "vector:3", "b_in_a")
        hi = reader.value(values["max"], f"{key}.max", "vector:3", "b_in_a")
        bad = np.flatnonzero(lo >= hi)
        if bad.size:
            axis = int(bad[0])
            raise reader.fail(f"{key}.max", f"expected min < max on every axis; {'xyz'[axis]} has min "
                              f"{lo[axis]:g} >= max {hi[axis]:g} mm")
        out.append(Obstacle(_escaped(name), lo, hi))
    return tuple(out)


def _geometry(reader: _Reader, raw: object, key: str) -> ArmGeometry:
    if raw is None:
        return NOMINAL_ZD130S
    values = _keys_of(reader, raw, key, BODIES, f"capsule radii in mm of some of {', '.join(BODIES)}")
    return NOMINAL_ZD130S.with_overrides(
        {name: _size(reader, v, _join(key, name), "a radius") for name, v in values.items()})


def _join(prefix: str, name: str) -> str:
    shown = _key_text(name)
    return f"{prefix}.{shown}" if prefix else shown


def _key_text(name: object) -> str:
    """A key as TOML would write it: bare when it can be, else quoted (so a message stays one line)."""
    name = str(name)
    if name and all(c.isascii() and (c.isalnum() or c in "_-") for c in name):
        return name
    return '"' + name.encode("unicode_escape").decode("ascii").replace('"', '\\"') + '"'


def _suggest(name: str, choices) -> str:
    choices = [str(c) for c in choices]
    by_lower = {c.lower(): c for c in choices}  # "ZD130S" and "a" are close to "zd130s" and "A"
    close = difflib.get_close_matches(str(name).lower(), list(by_lower), n=1, cutoff=0.6)
    return f"; did you mean {by_lower[close[0]]!r}?" if close else f"; expected one of {', '.join(choices)}"


def _expected(name: str, schema: dict) -> str:
    kind = schema[name][0]
    if kind == "table":
        return "a table"
    if kind == "string":
        return "a string"
    if kind == "number":
        if name in _RANGES:
            low, high, inclusive, unit = _RANGES[name]
            return _range_text(low, high, inclusive, unit)
        return "a number"
    counts = [int(c) for c in kind.split(":")[1].split("|")]
    return f"a list of {_count_text(counts)} numbers ({_UNITS[name]})"


def _range_text(low: float, high: float, inclusive: bool, unit: str) -> str:
    if math.isinf(high):
        return f"a number {'>=' if inclusive else '>'} {low:g} {unit}"
    if not inclusive:
        return f"a number > {low:g} {unit} and at most {high:g} {unit}"
    return f"a number from {low:g} to {high:g} {unit}"


def _count_text(counts: list[int]) -> str:
    return " or ".join(str(c) for c in counts)


def _listed(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:g}" for v in values) + "]"


def _describe(raw: object) -> str:
    if isinstance(raw, bool):
        return f"a boolean ({str(raw).lower()})"
    if isinstance(raw, str):
        return f"a string ('{shown_text(raw)}')"
    if isinstance(raw, dict):
        return "a table"
    if isinstance(raw, list):
        return f"a list of {len(raw)}"
    return f"{type(raw).__name__} ({raw!r})"


def available_memory_bytes() -> int:
    """Memory this process may still take: what the machine has free now (MemAvailable of
    /proc/meminfo, else the free pages), or less where the process runs under an address-space
    limit (``ulimit -v``, RLIMIT_AS): that limit less the address space it already holds."""
    free = _machine_free_bytes()
    room = _address_space_room_bytes()
    return free if room is None else min(free, room)


def _address_space_room_bytes() -> int | None:
    """RLIMIT_AS less this process's present virtual size (VmSize), or None without a limit."""
    try:
        import resource

        limit = resource.getrlimit(resource.RLIMIT_AS)[0]
        if limit == resource.RLIM_INFINITY or limit < 0:
            return None
        with open("/proc/self/statm", "rb") as f:
            size = int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (ImportError, OSError, ValueError, IndexError):
        return None
    return max(0, limit - size)


def _machine_free_bytes() -> int:
    """What the machine has free now: MemAvailable of /proc/meminfo, else the free pages."""
    try:
        with open("/proc/meminfo", "rb") as f:
            for line in f.read(64 * 1024).decode("ascii", "replace").splitlines():
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, AttributeError):
        return MEMORY_BUDGET_BYTES


def memory_budget_bytes() -> int:
    """Most memory one run may take: half of what is free now, at most MEMORY_BUDGET_BYTES."""
    return min(MEMORY_BUDGET_BYTES, available_memory_bytes() // 2)


def most_rows() -> int:
    """Most rows of a program the tool holds (a CSV to verify): MAX_SAMPLES, or what fits the
    memory budget at BYTES_PER_SAMPLE a row."""
    return int(min(MAX_SAMPLES, memory_budget_bytes() // BYTES_PER_SAMPLE))


class WorkExceeded(CellError):
    """A run that outgrew the work its cell was admitted with (raised during planning): an
    input error (exit 2) that names the key to change, like the estimate's refusal."""


@dataclass(frozen=True)
class WorkEstimate:
    """What a cell asks the planner for, estimated from the motion itself before any of it.

    ``raw_rows``: the generator's rows (the motion's straight-line time plus the corrector's
    settling bound, at most max_duration); ``program_rows``: the re-timed program's rows (the
    longer of the raw motion and what the joint limits alone need, with their slacks, at
    most max_duration); ``dense_points``: the densified repair path; ``limits_s``: the shortest
    program the joint limits allow (s), with the robot, joint and key that need it.
    """

    samples: int  # the generator's cap: max_duration / sample_time + 1
    raw_rows: int
    program_rows: int
    dense_points: int
    step_mm: float  # the largest programmed TCP step per sample
    motion_s: float  # the expected raw motion (s), straight lines plus settling, capped
    limits_s: float
    limits_binding: tuple[str, int, str, float] | None  # (robot, joint 1..4, limit key, travel deg)

    arrival_s: float = math.inf  # when the rigid pair reaches both goals (s; inf: not within its steps)
    files: bool = False  # the run writes the output files (plan), not only a report (check)

    @property
    def memory_bytes(self) -> float:
        """The run's peak: what it holds per row of the raw motion and the program, and with
        the files what writing the longer of the two adds; plus the densified path."""
        written = max(self.raw_rows, self.program_rows) * BYTES_PER_ROW_WRITTEN if self.files else 0
        return ((self.raw_rows + self.program_rows) * BYTES_PER_ROW_HELD + written
                + self.dense_points * BYTES_PER_DENSE_POINT)

    @property
    def seconds(self) -> float:
        return (self.raw_rows + self.program_rows) * SECONDS_PER_SAMPLE + self.dense_points * SECONDS_PER_DENSE_POINT


def estimate_work(cell: Cell, files: bool = False) -> WorkEstimate:
    """The work of :func:`planner.pipeline.plan` on ``cell``, estimated before any of it.

    The raw motion lasts about as long as the slower robot's straight line at its programmed
    speed plus the corrector's settling bound (:func:`settling_bound_s`); where the corrector
    does not settle (no gain, a gain too high for the period) the generator runs to max_duration.
    The program lasts at least what the joint limits alone need between the start and goal poses
    (:func:`limits_bound_s`), and about as long as the raw motion where its pace binds.
    The repair resamples the whole raw path so that no TCP moves more than its path step per
    sample: the point count is the motion's samples times the largest step in path steps (a
    robot at 1e6 mm/s in a 30 s motion asks for millions of points), capped as the repair caps it.
    ``files``: the run writes the output files (``plan``), which cost more per row than the run.
    """
    dt = cell.sample_time
    cap_s = cell.max_duration
    samples = _rows(cap_s, dt)
    robots = cell.robots.values()
    step = max(r.speed * dt for r in robots)
    straight_s = max(float(np.linalg.norm(r.goal - r.start[:3])) / r.speed for r in robots)
    settle_s = settling_bound_s(cell)
    arrival_s = rigid_motion_s(cell)
    motion_s = min(cap_s, arrival_s + settle_s)
    limits_s, binding = limits_bound_s(cell)
    program_s = min(cap_s, max(PROGRAM_LIMITS_SLACK * limits_s, PROGRAM_MOTION_SLACK * motion_s))
    factor = math.ceil(step / MAX_PATH_STEP_MM)
    dense = 0 if factor <= 1 else int(min(MAX_DENSE_SAMPLES, (math.ceil(min(cap_s, straight_s) / dt) + 1) * factor))
    return WorkEstimate(samples=samples, raw_rows=_rows(motion_s, dt), program_rows=_rows(program_s, dt),
                        dense_points=dense, step_mm=step, motion_s=motion_s, limits_s=limits_s,
                        limits_binding=binding, arrival_s=arrival_s, files=files)


#: Steps of rigid_motion_s over the slower robot's straight-line time.
_RIGID_STEPS = 400


def rigid_motion_s(cell: Cell) -> float:
    """How long the raw motion lasts, about (s): the pair as a rigid body, each TCP at its
    programmed velocity toward its goal, the part of their relative velocity along the TCP-TCP
    line shared between them by their gains (the corrector's steady state, docs/cell-format.md
    section 3), in _RIGID_STEPS Euler steps over the slower robot's straight-line time, for at
    most four times that; inf where the pair has not arrived by then (the generator then runs
    to max_duration). No gain on either robot: each follows its own line."""
    a, b = cell.robots["A"], cell.robots["B"]
    ax, ay, az = (float(v) for v in a.start[:3])
    bx, by, bz = (float(v) + float(o) for v, o in zip(b.start[:3], cell.b_in_a))
    gax, gay, gaz = (float(v) for v in a.goal)
    gbx, gby, gbz = (float(v) + float(o) for v, o in zip(b.goal, cell.b_in_a))
    va, vb = a.speed, b.speed
    k = a.gain + b.gain
    share = a.gain / k if k > 0.0 else None
    l0 = math.dist((ax, ay, az), (bx, by, bz))
    longest = max(math.dist((ax, ay, az), (gax, gay, gaz)) / va, math.dist((bx, by, bz), (gbx, gby, gbz)) / vb)
    if longest <= 0.0:
        return 0.0
    h = longest / _RIGID_STEPS
    for step in range(4 * _RIGID_STEPS):
        # each TCP's programmed velocity toward its goal (the last step lands on it), mm/s
        ex, ey, ez = gax - ax, gay - ay, gaz - az
        left_a = math.sqrt(ex * ex + ey * ey + ez * ez)
        f = 1.0 / h if left_a <= va * h else va / left_a
        uax, uay, uaz = ex * f, ey * f, ez * f
        ex, ey, ez = gbx - bx, gby - by, gbz - bz
        left_b = math.sqrt(ex * ex + ey * ey + ez * ez)
        f = 1.0 / h if left_b <= vb * h else vb / left_b
        ubx, uby, ubz = ex * f, ey * f, ez * f
        if left_a <= GOAL_REACHED_MM and left_b <= GOAL_REACHED_MM:
            return step * h
        if share is not None:  # the stretching speed along the line, shared by the gains
            lx, ly, lz = bx - ax, by - ay, bz - az
            length = math.sqrt(lx * lx + ly * ly + lz * lz) or 1.0
            lx, ly, lz = lx / length, ly / length, lz / length
            w = (ubx - uax) * lx + (uby - uay) * ly + (ubz - uaz) * lz
            wa, wb = share * w, (1.0 - share) * w
            uax, uay, uaz = uax + wa * lx, uay + wa * ly, uaz + wa * lz
            ubx, uby, ubz = ubx - wb * lx, uby - wb * ly, ubz - wb * lz
        ax, ay, az = ax + uax * h, ay + uay * h, az + uaz * h
        bx, by, bz = bx + ubx * h, by + uby * h, bz + ubz * h
        if share is not None:  # the Euler step's drift of the length, removed as the integral does
            lx, ly, lz = bx - ax, by - ay, bz - az
            length = math.sqrt(lx * lx + ly * ly + lz * lz) or 1.0
            d = (length - l0) / length
            ax, ay, az = ax + share * d * lx, ay + share * d * ly, az + share * d * lz
            d *= 1.0 - share
            bx, by, bz = bx - d * lx, by - d * ly, bz - d * lz
    return math.inf


def _rows(duration_s: float, dt: float) -> int:
    return int(math.floor(duration_s / dt + STEP_COUNT_SLACK)) + 1


def settling_bound_s(cell: Cell) -> float:
    """How long the corrector takes, at most, to bring the TCP-TCP distance error from 10 m to
    the generator's end tolerance (s); inf where it does not settle.

    The PI corrector on both robots (docs/cell-format.md section 3) gives the distance error
    e' = -K e - c I, I' = e with K = k_A + k_B and c = k_A / T_A + k_B / T_B: the roots of
    s^2 + K s + c decay at least at sigma = (K - sqrt(K^2 - 4 c)) / 2 (K / 2 where they are
    complex), and ln(1e4 mm / DISTANCE_SETTLED_MM) / sigma bounds the decay from any error a
    cell can have. Where K * sample_time >= 1 the discrete loop is far from that continuous one
    (unstable at 2): inf, the generator runs to max_duration.
    """
    a, b = cell.robots["A"], cell.robots["B"]
    k = a.gain + b.gain
    c = a.gain / a.integral_time + b.gain / b.integral_time
    if k <= 0.0 or k * cell.sample_time >= 1.0:
        return math.inf
    disc = k * k - 4.0 * c
    sigma = k / 2.0 if disc < 0.0 else (k - math.sqrt(disc)) / 2.0
    if sigma <= 0.0:
        return math.inf
    return math.log(MAX_STATION_MM / DISTANCE_SETTLED_MM) / sigma


def limits_bound_s(cell: Cell) -> tuple[float, tuple[str, int, str, float] | None]:
    """The shortest program the joint limits allow (s), and what needs it: (robot, joint 1..4,
    limit key, travel deg), or None where nothing moves or a pose is out of reach.

    Every joint moves at least from its start to its goal value (the inverse kinematics of both
    poses; JT1 and JT4 the shorter way round, whatever branch the repair takes), from rest to
    rest under its velocity, acceleration and jerk limits: :func:`rest_to_rest_s`. The program
    cannot be shorter; it is longer where the joints' peaks fall at different places.
    """
    from coordmotion.limits.kinematics import IKStatus, ik
    from coordmotion.planner.frames import task2base

    a, b = cell.robots["A"], cell.robots["B"]
    line0 = b.start[:3] + cell.b_in_a - a.start[:3]
    line1 = b.goal + cell.b_in_a - a.goal
    turn = math.degrees(math.atan2(line1[1], line1[0]) - math.atan2(line0[1], line0[0]))
    best, binding = 0.0, None
    for name, r in cell.robots.items():
        poses = np.array([r.start, [*r.goal, r.start[3] + turn]], dtype=np.float64)
        joints, status = ik(r.model.links, task2base(r.task_in_base, poses), continuous=False)
        if (status != IKStatus.OK).any():
            continue
        travel = np.abs(joints[1] - joints[0])
        for j in (0, 3):  # the shorter way round
            travel[j] = abs((joints[1, j] - joints[0, j] + 180.0) % 360.0 - 180.0)
        lim = r.limits
        jerk = lim.jerk if lim.jerk is not None else np.full(4, math.inf)
        for j in range(4):
            seconds, key = rest_to_rest_s(float(travel[j]), float(lim.velocity[j]), float(lim.acceleration[j]),
                                          float(jerk[j]))
            if seconds > best:
                best, binding = seconds, (name, j + 1, key, float(travel[j]))
    return best, binding


def rest_to_rest_s(distance: float, velocity: float, acceleration: float, jerk: float) -> tuple[float, str]:
    """The time-optimal rest-to-rest motion over ``distance`` (deg) under velocity, acceleration
    and jerk limits (deg/s, deg/s^2, deg/s^3; jerk inf: none): its duration (s), and the limit
    that sets it (the one reached: "velocity", else "acceleration", else "jerk").

    Ramping to a peak speed v takes t(v) = v/a + a/j over d(v) = v t(v) / 2 where v >= a^2 / j
    (a reached), else t(v) = 2 sqrt(v / j) over d(v) = v sqrt(v / j); the motion cruises at the
    velocity limit where 2 d(velocity) <= distance, else it peaks at the v with 2 d(v) = distance
    (found by bisection: d grows with v).
    """
    if distance <= 0.0:
        return 0.0, "velocity"

    def ramp(v: float) -> tuple[float, float]:
        if v * jerk >= acceleration * acceleration:
            t = v / acceleration + acceleration / jerk
            return t, v * t / 2.0
        t = 2.0 * math.sqrt(v / jerk)
        return t, v * t / 2.0

    t, d = ramp(velocity)
    if 2.0 * d <= distance:
        return 2.0 * t + (distance - 2.0 * d) / velocity, "velocity"
    lo, hi = 0.0, velocity
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if 2.0 * ramp(mid)[1] < distance else (lo, mid)
    peak = hi
    reached_acceleration = peak * jerk >= acceleration * acceleration
    return 2.0 * ramp(peak)[0], "acceleration" if reached_acceleration or math.isinf(jerk) else "jerk"


#: Bisection steps of rest_to_rest_s: 2^-60 of the velocity limit, far below round-off that matters.
_BISECTIONS = 60


def check_work(cell: Cell, files: bool = False) -> None:
    """Raise :class:`CellError` when ``cell`` asks for more than the time and memory budget, for
    a program longer than max_duration, or for a TCP step per sample the generator cannot
    resolve (docs/input-bounds.md)."""
    reader = _Reader(cell.path)
    for name, r in cell.robots.items():
        if r.speed * cell.sample_time > MAX_STEP_PER_SAMPLE_MM:
            raise reader.fail(
                f"robots.{name}.speed",
                f"expected at most {MAX_STEP_PER_SAMPLE_MM:g} mm of TCP motion per sample, got "
                f"{r.speed:g} mm/s * {cell.sample_time:g} s = {r.speed * cell.sample_time:g} mm; "
                f"lower the speed to {MAX_STEP_PER_SAMPLE_MM / cell.sample_time:g} mm/s or less")
    work = estimate_work(cell, files)
    # only where the raw run is expected to end: one that runs to max_duration is a no-go (kind
    # "goal") with no program, whatever the limits
    ends = work.arrival_s < cell.max_duration
    if ends and work.limits_binding is not None and work.limits_s > cell.max_duration + 2 * cell.sample_time:
        robot, joint, key, travel = work.limits_binding
        raise reader.fail(
            f"robots.{robot}.limits.{key}",
            f"the joint limits alone make the program at least {work.limits_s:.1f} s long (robot {robot} JT{joint} "
            f"moves at least {travel:.2f} deg from rest to rest at {_limit_text(cell, robot, joint)}), more than "
            f"max_duration = {cell.max_duration:g} s; raise robots.{robot}.limits.{key} or max_duration")
    memory = memory_budget_bytes()
    if work.memory_bytes > memory or work.seconds > TIME_BUDGET_S:
        # the densified path costs motion time * speed / 1 mm whatever the sample time: the
        # fastest robot's speed is the key to change when it dominates
        fastest = max(cell.robots, key=lambda n: cell.robots[n].speed)
        dense_rules = work.dense_points * BYTES_PER_DENSE_POINT > work.memory_bytes / 2
        dense = (f" and {work.dense_points:,} points of the repair path ({work.step_mm:g} mm per "
                 f"sample densified to 1 mm)" if work.dense_points else "")
        advice = (f"lower robot {fastest}'s speed" if dense_rules else "lower max_duration or raise sample_time")
        rows = (f"{work.raw_rows:,} raw rows ({work.motion_s:.1f} s of motion) and {work.program_rows:,} program "
                f"rows, at most {work.samples:,} samples (max_duration {cell.max_duration:g} s / sample_time "
                f"{cell.sample_time:g} s)")
        raise reader.fail(
            f"robots.{fastest}.speed" if dense_rules else "max_duration",
            f"the cell asks for {rows}{dense}: about {bytes_text(work.memory_bytes)} and "
            f"{work.seconds:.0f} s of work; expected at most {bytes_text(memory)} (half of the "
            f"{bytes_text(available_memory_bytes())} free to this process now, at most "
            f"{MEMORY_BUDGET_BYTES / 2**30:.0f} GB) and {TIME_BUDGET_S:g} s; {advice}")


def check_program(cell: Cell, duration_s: float, what: str) -> None:
    """Stop a run whose re-timed program (``what``: which bound, e.g. "the time-optimal
    program") of ``duration_s`` seconds outgrows what its cell was admitted with: longer than
    max_duration, or more rows than the memory budget holds now. Raises :class:`WorkExceeded`."""
    reader = _Reader(cell.path)
    if not math.isfinite(duration_s):
        return  # no timing found: the timing's own failure reports it
    if duration_s > cell.max_duration + 2 * cell.sample_time:
        raise WorkExceeded(reader.fail(
            "max_duration", f"{what} is {duration_s:.1f} s long, more than max_duration = {cell.max_duration:g} s "
            f"(the estimate at validation was {estimate_work(cell).limits_s:.1f} s): raise the joint limits "
            f"or max_duration").args[0])
    rows = _rows(duration_s, cell.sample_time)
    need = rows * BYTES_PER_ROW_HELD
    memory = memory_budget_bytes()
    if need > memory:
        raise WorkExceeded(reader.fail(
            "max_duration", f"{what} is {duration_s:.1f} s long, {rows:,} rows at {cell.sample_time:g} s: about "
            f"{bytes_text(need)}, more than the {bytes_text(memory)} this run may still take (the estimate at "
            f"validation was {estimate_work(cell).program_rows:,} rows); raise the joint limits or sample_time").args[0])


def raw_rows_allowed(cell: Cell) -> int:
    """Most rows the generator may make for ``cell`` before it is stopped: what the memory
    budget holds now at BYTES_PER_ROW_HELD (a run within max_duration that fits never is)."""
    return int(memory_budget_bytes() // BYTES_PER_ROW_HELD)


def raw_run_outgrown(cell: Cell, rows: int) -> WorkExceeded:
    """The error of a generator run stopped after ``rows`` rows without ending (see raw_rows_allowed)."""
    work = estimate_work(cell)
    return WorkExceeded(_Reader(cell.path).fail(
        "max_duration", f"the generator ran {rows:,} rows ({rows * cell.sample_time:.1f} s) without ending, past its "
        f"estimate of {work.raw_rows:,} rows ({work.motion_s:.1f} s of motion), and more would not fit the "
        f"{bytes_text(memory_budget_bytes())} this run may take (up to max_duration = {cell.max_duration:g} s "
        f"needs about {bytes_text(work.samples * BYTES_PER_ROW_HELD)}); lower max_duration or raise "
        f"sample_time").args[0])


def _limit_text(cell: Cell, robot: str, joint: int) -> str:
    lim = cell.robots[robot].limits
    parts = [f"{lim.velocity[joint - 1]:g} deg/s", f"{lim.acceleration[joint - 1]:g} deg/s^2"]
    if lim.jerk is not None:
        parts.append(f"{lim.jerk[joint - 1]:g} deg/s^3")
    return ", ".join(parts)


def bytes_text(count: float) -> str:
    """Bytes for a person: GB (2**30) with one decimal from 1 GB up, else whole MB (2**20)."""
    return f"{count / 2**30:.1f} GB" if count >= 2**30 else f"{count / 2**20:.0f} MB"


# --- the controllers' keys: [controllers], robots.X.tool, [robots.X.payload] (planner.controllers) ---

def parse_controllers(raw: dict | None, path: str) -> Controllers:
    """Validate the cell's ``[controllers]`` table (None where the cell has none)."""
    if raw is None:
        return DEFAULT_CONTROLLERS
    if not isinstance(raw, dict):
        raise _Reader(path).fail("controllers", f"expected a table with [controllers.A] and/or [controllers.B], got {_describe(raw)}")
    for name in raw:
        if name not in ROBOT_NAMES:
            raise _Reader(path).fail(f"controllers.{_key_text(name)}", "unknown robot; expected A or B" + _suggest(name, ROBOT_NAMES))
    handshakes, placeholder = {}, []
    for name in ROBOT_NAMES:
        if name not in raw:
            handshakes[name] = DEFAULT_HANDSHAKE
            placeholder.append(name)
            continue
        handshakes[name] = _handshake(raw[name], path, f"controllers.{name}")
    return Controllers(handshakes, tuple(placeholder))


def _handshake(raw: object, path: str, key: str) -> Handshake:
    if not isinstance(raw, dict):
        raise _Reader(path).fail(key, f"expected a table with {', '.join(HANDSHAKE_KEYS)}, got {_describe(raw)}")
    for name in raw:
        if name not in HANDSHAKE_KEYS:
            raise _Reader(path).fail(f"{key}.{_key_text(name)}", "unknown key" + _suggest(name, HANDSHAKE_KEYS))
    values = {}
    for name, (numbers, kind, meaning) in HANDSHAKE_KEYS.items():
        where = f"{key}.{name}"
        expected = f"an integer {kind} signal number from {numbers[0]} to {numbers[-1]} ({meaning})"
        if name not in raw:
            raise _Reader(path).fail(where, f"missing; expected {expected}")
        value = raw[name]
        if isinstance(value, bool) or not isinstance(value, int) or value not in numbers:
            raise _Reader(path).fail(where, f"expected {expected}, got {_describe(value)}")
        values[name] = value
    if values["ready_out"] == values["done_out"]:
        raise _Reader(path).fail(f"{key}.done_out", f"expected an output other than ready_out ({values['ready_out']}): "
                    "the partner would read 'done' as 'ready'")
    return Handshake(**values)


def parse_tool(raw: object, path: str, key: str) -> Tool | None:
    """Validate ``robots.X.tool`` (``key`` is that path): six numbers x, y, z (mm), o, a, t (deg)."""
    if raw is None:
        return None
    expected = "a list of 6 numbers: the controller's TOOL as x, y, z in mm and o, a, t in deg"
    if not isinstance(raw, list):
        raise _Reader(path).fail(key, f"expected {expected}, got {_describe(raw)}")
    if len(raw) != 6:
        raise _Reader(path).fail(key, f"expected {expected}, got {len(raw)} values")
    values = tuple(_Reader(path).number(v, f"{key}[{i}]") for i, v in enumerate(raw))
    for i, v in enumerate(values):
        limit, unit = (TOOL_OFFSET_MM, "mm") if i < 3 else (TOOL_ANGLE_DEG, "deg")
        if abs(v) > limit:
            raise _Reader(path).fail(f"{key}[{i}]", f"expected a number from {-limit:g} to {limit:g} {unit} "
                                     f"({'xyzoat'[i]} of the TOOL), got {_shown_number(raw[i])}")
    return Tool(values)


def parse_payload(raw: object, path: str, key: str) -> Payload | None:
    """Validate ``[robots.X.payload]``: ``mass`` > 0 kg and ``centre_of_gravity`` [x, y, z] mm."""
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise _Reader(path).fail(key, f"expected a table with mass (kg) and centre_of_gravity (mm), got {_describe(raw)}")
    for name in raw:
        if name not in PAYLOAD_KEYS:
            raise _Reader(path).fail(f"{key}.{_key_text(name)}", "unknown key" + _suggest(name, PAYLOAD_KEYS))
    mass_range = f"a number > 0 kg and at most {MAX_PAYLOAD_KG:g} kg"
    if "mass" not in raw:
        raise _Reader(path).fail(f"{key}.mass", f"missing; expected {mass_range}")
    mass = _Reader(path).number(raw["mass"], f"{key}.mass")
    if not 0.0 < mass <= MAX_PAYLOAD_KG:
        raise _Reader(path).fail(f"{key}.mass", f"expected {mass_range}, got {_shown_number(raw['mass'])}")
    cog = raw.get("centre_of_gravity", [0.0, 0.0, 0.0])
    where = f"{key}.centre_of_gravity"
    if not isinstance(cog, list) or len(cog) != 3:
        got = f"{len(cog)} values" if isinstance(cog, list) else _describe(cog)
        raise _Reader(path).fail(where, f"expected a list of 3 numbers (x, y, z in mm, tool flange frame), got {got}")
    centre = tuple(_Reader(path).number(v, f"{where}[{i}]") for i, v in enumerate(cog))
    for i, v in enumerate(centre):
        if abs(v) > TOOL_OFFSET_MM:
            raise _Reader(path).fail(f"{where}[{i}]", f"expected a number from {-TOOL_OFFSET_MM:g} to "
                                     f"{TOOL_OFFSET_MM:g} mm, got {_shown_number(cog[i])}")
    return Payload(mass, centre)
