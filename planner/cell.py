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

from coordmotion.limits.tolerances import (LIMIT_RELATIVE_SLACK, MAX_DENSE_SAMPLES, MAX_PATH_STEP_MM, MIN_START_DISTANCE_MM,
                               STEP_COUNT_SLACK)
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
#: Memory per raw sample (a generator row, its IK, the checks, the repair, the CSV text and the
#: plots) and per point of the densified repair path, bytes; measured (see docs/input-bounds.md):
#: a plan of the paper cell at 0.1 ms grows its address space by about 2 050 B a raw row at its
#: peak (the time-optimal reference of the timing stage), so 2 500 leaves a fifth in hand
#: (tests/planner/test_memory_cap.py checks the estimate against a measured peak).
BYTES_PER_SAMPLE, BYTES_PER_DENSE_POINT = 2_500, 8_000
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
    "integral_time": (0.0, 1e6, False, "s"),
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
            if abs(v) > limit:
                span = f"at most {limit:g}" if name in _RATE_KEYS else f"from {-limit:g} to {limit:g}"
                raise self.fail(f"{key}[{i}]", f"expected a number {span} {unit}, got {_shown_number(raw[i])}")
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


def load_cell(path: str | Path) -> Cell:
    """Read and validate the cell file at ``path``; raise :class:`CellError` on any mistake."""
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
    check_work(cell)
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


@dataclass(frozen=True)
class WorkEstimate:
    """What a cell asks the planner for, at worst: raw samples (the generator may run to
    max_duration), points of the densified repair path, and the memory (bytes) and time (s)."""

    samples: int
    dense_points: int
    step_mm: float  # the largest programmed TCP step per sample

    @property
    def memory_bytes(self) -> float:
        return self.samples * BYTES_PER_SAMPLE + self.dense_points * BYTES_PER_DENSE_POINT

    @property
    def seconds(self) -> float:
        return self.samples * SECONDS_PER_SAMPLE + self.dense_points * SECONDS_PER_DENSE_POINT


def estimate_work(cell: Cell) -> WorkEstimate:
    """The work of :func:`planner.pipeline.plan` on ``cell``, estimated before any of it.

    The repair resamples the whole raw path so that no TCP moves more than its path step per
    sample: the point count is the motion's samples times the largest step in path steps (a
    robot at 1e6 mm/s in a 30 s motion asks for millions of points), capped as the repair caps it.
    """
    # the repair's own bounds (limits.tolerances), read here, not copied

    dt = cell.sample_time
    samples = int(math.floor(cell.max_duration / dt + STEP_COUNT_SLACK)) + 1
    robots = cell.robots.values()
    step = max(r.speed * dt for r in robots)
    motion_s = min(cell.max_duration, max(float(np.linalg.norm(r.goal - r.start[:3])) / r.speed for r in robots))
    factor = math.ceil(step / MAX_PATH_STEP_MM)
    dense = 0 if factor <= 1 else int(min(MAX_DENSE_SAMPLES, (math.ceil(motion_s / dt) + 1) * factor))
    return WorkEstimate(samples=samples, dense_points=dense, step_mm=step)


def check_work(cell: Cell) -> None:
    """Raise :class:`CellError` when ``cell`` asks for more than the time and memory budget, or
    for a TCP step per sample the generator cannot resolve (docs/input-bounds.md)."""
    reader = _Reader(cell.path)
    for name, r in cell.robots.items():
        if r.speed * cell.sample_time > MAX_STEP_PER_SAMPLE_MM:
            raise reader.fail(
                f"robots.{name}.speed",
                f"expected at most {MAX_STEP_PER_SAMPLE_MM:g} mm of TCP motion per sample, got "
                f"{r.speed:g} mm/s * {cell.sample_time:g} s = {r.speed * cell.sample_time:g} mm; "
                f"lower the speed to {MAX_STEP_PER_SAMPLE_MM / cell.sample_time:g} mm/s or less")
    work = estimate_work(cell)
    memory = memory_budget_bytes()
    if work.memory_bytes > memory or work.seconds > TIME_BUDGET_S:
        # the densified path costs motion time * speed / 1 mm whatever the sample time: the
        # fastest robot's speed is the key to change when it dominates
        fastest = max(cell.robots, key=lambda n: cell.robots[n].speed)
        dense_rules = work.dense_points * BYTES_PER_DENSE_POINT > work.samples * BYTES_PER_SAMPLE
        dense = (f" and {work.dense_points:,} points of the repair path ({work.step_mm:g} mm per "
                 f"sample densified to 1 mm)" if work.dense_points else "")
        advice = (f"lower robot {fastest}'s speed" if dense_rules else "lower max_duration or raise sample_time")
        raise reader.fail(
            f"robots.{fastest}.speed" if dense_rules else "max_duration",
            f"the cell asks for {work.samples:,} samples (max_duration {cell.max_duration:g} s / sample_time "
            f"{cell.sample_time:g} s){dense}: about {_bytes_text(work.memory_bytes)} and "
            f"{work.seconds:.0f} s of work; expected at most {_bytes_text(memory)} (half of the "
            f"{_bytes_text(available_memory_bytes())} free to this process now, at most "
            f"{MEMORY_BUDGET_BYTES / 2**30:.0f} GB) and {TIME_BUDGET_S:g} s; {advice}")


def _bytes_text(count: float) -> str:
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
    return Tool(tuple(_Reader(path).number(v, f"{key}[{i}]") for i, v in enumerate(raw)))


def parse_payload(raw: object, path: str, key: str) -> Payload | None:
    """Validate ``[robots.X.payload]``: ``mass`` > 0 kg and ``centre_of_gravity`` [x, y, z] mm."""
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise _Reader(path).fail(key, f"expected a table with mass (kg) and centre_of_gravity (mm), got {_describe(raw)}")
    for name in raw:
        if name not in PAYLOAD_KEYS:
            raise _Reader(path).fail(f"{key}.{_key_text(name)}", "unknown key" + _suggest(name, PAYLOAD_KEYS))
    if "mass" not in raw:
        raise _Reader(path).fail(f"{key}.mass", "missing; expected a number > 0 kg")
    mass = _Reader(path).number(raw["mass"], f"{key}.mass")
    if mass <= 0.0:
        raise _Reader(path).fail(f"{key}.mass", f"expected a number > 0 kg, got {raw['mass']!r}")
    cog = raw.get("centre_of_gravity", [0.0, 0.0, 0.0])
    where = f"{key}.centre_of_gravity"
    if not isinstance(cog, list) or len(cog) != 3:
        got = f"{len(cog)} values" if isinstance(cog, list) else _describe(cog)
        raise _Reader(path).fail(where, f"expected a list of 3 numbers (x, y, z in mm, tool flange frame), got {got}")
    return Payload(mass, tuple(_Reader(path).number(v, f"{where}[{i}]") for i, v in enumerate(cog)))
