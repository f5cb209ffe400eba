"""planner/cell.py: the bad-cell corpus, defaults and sources of good cells, random valid cells.

The bad files are tests/fixtures/bad/*.toml; each says in its header which key path the
message must name and a piece of what it must say was expected (see the README there).
"""

from __future__ import annotations

import copy
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from coordmotion.limits.models import LIMIT_KEYS, MODELS, SOURCE_CELL
from coordmotion.planner.cell import MIN_START_DISTANCE_MM, Cell, CellError, RobotTask, load_cell, parse_cell

ROOT = Path(__file__).resolve().parents[2]
BAD = ROOT / "tests" / "fixtures" / "bad"
GOOD = ROOT / "tests" / "fixtures" / "good"
PAPER = ROOT / "cells" / "paper_table2.toml"

#: Files that cannot carry an "# expect:" header line.
HEADERLESS = {"empty.toml": ("-", "the file is empty; expected a cell")}


def bad_expectation(path: Path) -> tuple[str | None, str]:
    """(key path or None, message fragment) from a bad fixture's "# expect:" header line."""
    if path.name in HEADERLESS:
        key, fragment = HEADERLESS[path.name]
    else:
        head = path.read_bytes().split(b"\n")[:2]
        line = head[1].decode("ascii")
        assert line.startswith("# expect: "), f"{path.name}: second line must be '# expect: KEY | TEXT'"
        key, fragment = (part.strip() for part in line[len("# expect: "):].split(" | ", 1))
    return (None if key == "-" else key), fragment


BAD_FILES = sorted(BAD.glob("*.toml"))


def test_the_bad_corpus_is_large_and_listed():
    assert len(BAD_FILES) >= 25
    readme = (BAD / "README.md").read_text(encoding="utf-8")
    for path in BAD_FILES:
        assert f"`{path.name}`" in readme, f"{path.name} is not listed in tests/fixtures/bad/README.md"
    # each file a different mistake: no two expect the same (key path, message)
    expectations = [bad_expectation(p) for p in BAD_FILES]
    keyed = [e for e in expectations if e[0] is not None]
    assert len(set(keyed)) == len(keyed)


@pytest.mark.parametrize("path", BAD_FILES, ids=lambda p: p.stem)
def test_bad_cell_raises_one_line_naming_file_key_and_expectation(path):
    key, fragment = bad_expectation(path)
    with pytest.raises(CellError) as info:
        load_cell(path)
    message = str(info.value)
    assert "\n" not in message and "\r" not in message
    assert message.startswith(f"{path}: ")
    if key is not None:
        assert f": {key}" in message, message
    assert fragment.lower() in message.lower(), message


def test_missing_file_and_folder_are_cell_errors(tmp_path):
    missing = tmp_path / "missing.toml"
    with pytest.raises(CellError, match="no such file"):
        load_cell(missing)
    folder = tmp_path / "cell.toml"
    folder.mkdir()
    with pytest.raises(CellError, match="is a folder, expected a cell file"):
        load_cell(folder)


def test_key_paths_in_messages_have_no_raw_control_characters():
    data = tomllib.loads(PAPER.read_text(encoding="utf-8"))
    data["robots"]["A\tB"] = {}
    with pytest.raises(CellError) as info:
        parse_cell(data, "cell.toml", "cell")
    assert '"A\\tB"' in str(info.value) and "\t" not in str(info.value)


# --- good cells -------------------------------------------------------------------------------


def test_defaults_of_a_minimal_cell():
    cell = load_cell(GOOD / "minimal.toml")
    assert isinstance(cell, Cell)
    assert cell.name == "minimal"  # the file's stem
    assert cell.sample_time == 0.001
    assert cell.distance_tolerance == 2.0
    assert cell.max_duration == 600.0
    assert cell.path == str(GOOD / "minimal.toml")
    np.testing.assert_array_equal(cell.b_in_a, [800.0, -600.0, 0.0])
    for name in "AB":
        robot = cell.robots[name]
        assert isinstance(robot, RobotTask) and robot.name == name
        assert robot.model is MODELS["zd130s"]
        assert robot.goal.shape == (3,) and robot.goal_gamma is None
        lim = robot.limits
        assert lim.jerk is None  # the model sets no jerk limit (spec)
        for key in ("position_min", "position_max", "velocity", "acceleration"):
            assert "nominal" in lim.sources[key] and "model default" in lim.sources[key]
        # the spec's default limits, written out
        np.testing.assert_array_equal(lim.position_min, [-180, -45, -100, -360])
        np.testing.assert_array_equal(lim.position_max, [180, 95, 30, 360])
        np.testing.assert_array_equal(lim.velocity, [130, 130, 130, 300])
        np.testing.assert_array_equal(lim.acceleration, [400, 400, 400, 1000])
        assert lim.as_dict()["jerk"] == {"value": None, "unit": "deg/s^3", "source": "not set"}


def test_a_byte_order_mark_is_accepted():
    with_bom = load_cell(GOOD / "bom.toml")
    plain = load_cell(GOOD / "minimal.toml")
    assert with_bom.name == "bom"
    np.testing.assert_array_equal(with_bom.robots["B"].goal, plain.robots["B"].goal)


def test_limit_overrides_come_from_the_cell_file_and_the_rest_stays_nominal():
    cell = load_cell(GOOD / "partial_limits.toml")
    assert cell.name == "partial limits"
    assert (cell.sample_time, cell.distance_tolerance, cell.max_duration) == (0.004, 0.5, 120.0)
    a, b = cell.robots["A"].limits, cell.robots["B"].limits
    np.testing.assert_array_equal(a.velocity, [100, 110, 120, 250])
    np.testing.assert_array_equal(a.position_max, [170, 90, 25, 350])
    assert a.sources["velocity"] == SOURCE_CELL == "cell file"
    assert a.sources["position_max"] == SOURCE_CELL
    assert "nominal" in a.sources["position_min"] and "nominal" in a.sources["acceleration"]
    assert a.jerk is None
    np.testing.assert_array_equal(b.jerk, [4000, 4000, 4000, 10000])
    assert b.sources["jerk"] == SOURCE_CELL
    assert all("nominal" in b.sources[k] for k in ("position_min", "position_max", "velocity", "acceleration"))
    report = a.as_dict()
    assert report["velocity"] == {"value": [100.0, 110.0, 120.0, 250.0], "unit": "deg/s", "source": "cell file"}
    assert cell.robots["A"].gain == 0.0 and cell.robots["A"].speed == 10.0


def test_goal_with_four_values_keeps_gamma_apart():
    cell = load_cell(PAPER)
    a = cell.robots["A"]
    np.testing.assert_array_equal(a.goal, [300.0, 500.0, 100.0])
    assert a.goal_gamma == 0.0 and cell.robots["B"].goal_gamma == 0.0  # Table 2's goal gammas
    np.testing.assert_array_equal(cell.robots["B"].goal, [300.0, 1700.0, 100.0])
    three = load_cell(PAPER.parent / "cycle_4ms.toml")  # goals of three values: no gamma
    assert three.robots["A"].goal_gamma is None and three.robots["B"].goal_gamma is None
    assert cell.name == "paper-table2"


def _paper_data() -> dict:
    return tomllib.loads(PAPER.read_text(encoding="utf-8"))


@pytest.mark.parametrize("value", [1e-4, 0.1, 0.05, 1])
def test_sample_time_bounds_are_inclusive(value):
    data = _paper_data()
    data["sample_time"] = value
    if value == 1:
        with pytest.raises(CellError, match="sample_time: expected a number from 0.0001 to 0.1 s"):
            parse_cell(data, "c.toml", "c")
    else:
        assert parse_cell(data, "c.toml", "c").sample_time == value


@pytest.mark.parametrize("value", [0.0999999, 0.1000001, 0.0001001, 0.0000999])
def test_sample_time_just_inside_and_outside(value):
    data = _paper_data()
    data["sample_time"] = value
    if 1e-4 <= value <= 0.1:
        parse_cell(data, "c.toml", "c")
    else:
        with pytest.raises(CellError, match="sample_time"):
            parse_cell(data, "c.toml", "c")


def test_start_gap_at_the_documented_minimum():
    data = _paper_data()
    # A starts at (0, 0, 100) in ZA; B at b_in_a + start_B = (800, -600, 100). Put B's start
    # at exactly MIN_START_DISTANCE_MM along +x from A's, then a little nearer.
    data["robots"]["B"]["start"] = [-800.0 + MIN_START_DISTANCE_MM, 600.0, 100.0, 0.0]
    _rigid_goal_b(data)
    parse_cell(data, "c.toml", "c")
    data["robots"]["B"]["start"] = [-800.0 + 0.999 * MIN_START_DISTANCE_MM, 600.0, 100.0, 0.0]
    _rigid_goal_b(data)
    with pytest.raises(CellError, match="robots.B.start: the two start TCPs coincide"):
        parse_cell(data, "c.toml", "c")


def test_parse_cell_does_not_modify_its_input():
    data = _paper_data()
    before = copy.deepcopy(data)
    parse_cell(data, "c.toml", "c")
    assert data == before


# --- random valid cells (hypothesis): parsing only -------------------------------------------


def toml_string(s: str) -> str:
    """A TOML basic string: quote, backslash and control characters escaped."""
    out = []
    for ch in s:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def toml_value(v) -> str:
    if isinstance(v, bool):
        raise TypeError("no booleans in a cell")
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        assert math.isfinite(v)
        return repr(v)  # shortest round-trip form, valid TOML (1e-05, 1.5e+20, -0.0)
    if isinstance(v, str):
        return toml_string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v))


def toml_document(doc: dict, inline_limits: bool) -> str:
    """A small TOML writer for cell documents: top-level scalars, [frames], [robots.X](.limits)."""
    lines = [f"{k} = {toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    lines += ["", "[frames]"] + [f"{k} = {toml_value(v)}" for k, v in doc["frames"].items()]
    for name, robot in doc["robots"].items():
        lines += ["", f"[robots.{name}]"]
        limits = robot.get("limits")
        lines += [f"{k} = {toml_value(v)}" for k, v in robot.items() if k != "limits"]
        if limits is not None and inline_limits:
            lines.append(f"limits = {toml_value(limits)}")
        elif limits is not None:
            lines += ["", f"[robots.{name}.limits]"] + [f"{k} = {toml_value(v)}" for k, v in limits.items()]
    return "\n".join(lines) + "\n"


def number(lo: float, hi: float, *, lo_open: bool = False):
    """Floats (and where the range holds some, integers) in [lo, hi] (or (lo, hi])."""
    floats = st.floats(lo, hi, exclude_min=lo_open, allow_nan=False, allow_infinity=False)
    ilo, ihi = math.ceil(lo) + (1 if lo_open and float(math.ceil(lo)) == lo else 0), math.floor(hi)
    if ilo <= ihi:
        return st.one_of(floats, st.integers(ilo, ihi))
    return floats


def vec(n: int, lo: float, hi: float, **kw):
    return st.lists(number(lo, hi, **kw), min_size=n, max_size=n)


DEFAULTS = MODELS["zd130s"].default_limits


@st.composite
def limits_tables(draw):
    keys = draw(st.sets(st.sampled_from(LIMIT_KEYS)))
    out = {}
    if "position_min" in keys and "position_max" in keys:
        lows, highs = [], []
        for _ in range(4):
            lo = draw(st.floats(-720, 720))
            width = draw(st.floats(1e-3, 720))
            lows.append(lo)
            highs.append(lo + width)
        out["position_min"], out["position_max"] = lows, highs
    elif "position_min" in keys:  # below the model's default maximum
        out["position_min"] = [draw(st.floats(-720, float(h) - 1e-3)) for h in DEFAULTS.position_max]
    elif "position_max" in keys:  # above the model's default minimum
        out["position_max"] = [draw(st.floats(float(lo) + 1e-3, 720)) for lo in DEFAULTS.position_min]
    for key in ("velocity", "acceleration", "jerk"):
        if key in keys:
            out[key] = draw(vec(4, 0.0, 1e6, lo_open=True))
    return out


@st.composite
def robot_tables(draw):
    robot = {
        "model": "zd130s",
        "task_frame": draw(vec(4, -5000, 5000)),
        "start": draw(vec(4, -2000, 2000)),
        "goal": draw(st.one_of(vec(3, -2000, 2000), vec(4, -2000, 2000))),
        "speed": draw(number(0.0, 1e4, lo_open=True)),
        "gain": draw(number(0.0, 1e4)),
        "integral_time": draw(number(0.0, 1e3, lo_open=True)),
    }
    if draw(st.booleans()):
        robot["limits"] = draw(limits_tables())
    keys = list(robot)
    order = draw(st.permutations(keys))  # key order does not matter in TOML
    return {k: robot[k] for k in order}


@st.composite
def cell_documents(draw):
    doc: dict = {}
    if draw(st.booleans()):
        # printable: control characters are escaped (test_control_characters_in_the_name_are_escaped)
        doc["name"] = draw(st.text(min_size=1, max_size=20).filter(lambda s: s.strip() and s.isprintable()))
    if draw(st.booleans()):
        doc["sample_time"] = draw(st.floats(1e-4, 0.1))
    if draw(st.booleans()):
        doc["distance_tolerance"] = draw(number(0.0, 1e3, lo_open=True))
    if draw(st.booleans()):
        # at most MAX_SAMPLES samples of motion (planner.cell): 1e7 * sample_time seconds
        longest = 1e7 * doc.get("sample_time", 0.001)
        doc["max_duration"] = draw(number(0.0, min(1e4, longest), lo_open=True))
    doc["frames"] = {"b_in_a": draw(vec(3, -5000, 5000))}
    doc["robots"] = {"A": draw(robot_tables()), "B": draw(robot_tables())}
    _rigid_goal_b(doc)
    return doc


def _rigid_goal_b(doc: dict) -> None:
    """B's goal moved so that the pair translates as a rigid body (A's move, given to B): the
    goals keep the start distance, as a valid cell must (the frames share their orientation)."""
    a, b = doc["robots"]["A"], doc["robots"]["B"]
    b["goal"] = [b["start"][i] + a["goal"][i] - a["start"][i] for i in range(3)] + list(b["goal"][3:])


def _start_gap(doc: dict) -> float:
    a = np.array(doc["robots"]["A"]["start"][:3], dtype=float)
    b = np.array(doc["robots"]["B"]["start"][:3], dtype=float) + np.array(doc["frames"]["b_in_a"], dtype=float)
    return float(np.linalg.norm(b - a))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(doc=cell_documents(), inline=st.booleans())
def test_random_valid_cells_parse_and_keep_their_values(doc, inline):
    assume(_start_gap(doc) >= MIN_START_DISTANCE_MM * 1.001)
    text = toml_document(doc, inline)
    assert tomllib.loads(text) == doc  # the writer is right (ints stay ints, floats round-trip)
    cell = parse_cell(tomllib.loads(text), "random.toml", default_name="random")
    assert cell.name == doc.get("name", "random")
    assert cell.sample_time == doc.get("sample_time", 0.001)
    assert cell.distance_tolerance == doc.get("distance_tolerance", 2.0)
    assert cell.max_duration == doc.get("max_duration", 600.0)
    for name in "AB":
        given_robot, robot = doc["robots"][name], cell.robots[name]
        np.testing.assert_array_equal(robot.task_in_base, given_robot["task_frame"])
        np.testing.assert_array_equal(robot.start, given_robot["start"])
        np.testing.assert_array_equal(robot.goal, given_robot["goal"][:3])
        assert robot.goal_gamma == (given_robot["goal"][3] if len(given_robot["goal"]) == 4 else None)
        assert (robot.speed, robot.gain, robot.integral_time) == (
            given_robot["speed"], given_robot["gain"], given_robot["integral_time"])
        overrides = given_robot.get("limits", {})
        for key in LIMIT_KEYS:
            value = getattr(robot.limits, key)
            if key in overrides:
                np.testing.assert_array_equal(value, overrides[key])
                assert robot.limits.sources[key] == SOURCE_CELL
            elif key == "jerk":
                assert value is None
            else:
                np.testing.assert_array_equal(value, getattr(DEFAULTS, key))
                assert "nominal" in robot.limits.sources[key]


@settings(max_examples=50, deadline=None)
@given(doc=cell_documents(),
       robot=st.sampled_from("AB"),
       key=st.sampled_from(["speed", "integral_time"]),
       bad=st.one_of(st.floats(max_value=0.0, allow_nan=False), st.just(float("nan")),
                     st.just(float("inf")), st.integers(max_value=0)))
def test_a_non_positive_or_non_finite_value_names_its_key(doc, robot, key, bad):
    assume(_start_gap(doc) >= MIN_START_DISTANCE_MM * 1.001)
    doc["robots"][robot][key] = bad
    with pytest.raises(CellError) as info:
        parse_cell(doc, "random.toml", default_name="random")
    message = str(info.value)
    assert message.startswith(f"random.toml: robots.{robot}.{key}: expected")
    assert "\n" not in message


# --- bounds: every value finite and physical, every read bounded (docs/input-bounds.md) ----------

SLOW = GOOD / "slow_pair.toml"


def _slow_doc() -> dict:
    return tomllib.loads(SLOW.read_text(encoding="utf-8"))


@pytest.mark.parametrize("where, value, fragment", [
    (("frames", "b_in_a", 0), 50000.5, "frames.b_in_a[0]: expected a number from -50000 to 50000 mm"),
    (("robots", "A", "start", 1), -1e308, "robots.A.start[1]: expected a number from -50000 to 50000 mm"),
    (("robots", "B", "task_frame", 3), 10000.5, "robots.B.task_frame[3]: expected a number from -10000 to 10000 deg"),
    (("robots", "A", "goal", 2), 1e155, "robots.A.goal[2]: expected a number from -50000 to 50000 mm"),
    (("robots", "B", "speed"), 10000.5, "robots.B.speed: expected a number > 0 mm/s and at most 10000 mm/s"),
    (("robots", "A", "gain"), 1e5, "robots.A.gain: expected a number from 0 to 10000 1/s"),
    (("robots", "A", "integral_time"), 2e6, "robots.A.integral_time: expected a number > 0 s and at most 1e+06 s"),
    (("distance_tolerance",), 1e4 * 1.0001, "distance_tolerance: expected a number > 0 mm and at most 10000 mm"),
])
def test_a_value_beyond_its_physical_range_names_key_and_range(where, value, fragment):
    doc = _slow_doc()
    target = doc
    for step in where[:-1]:
        target = target[step]
    target[where[-1]] = value
    with pytest.raises(CellError) as info:
        parse_cell(doc, "cell.toml", "cell")
    assert str(info.value).startswith("cell.toml: " + fragment), str(info.value)


@pytest.mark.parametrize("value", [50000.0, -50000.0])
def test_a_position_at_its_bound_is_accepted(value):
    doc = _slow_doc()
    doc["robots"]["A"]["task_frame"][0] = value
    assert parse_cell(doc, "cell.toml", "cell").robots["A"].task_in_base[0] == value


def test_a_missing_number_says_its_range_once():
    doc = _slow_doc()
    del doc["robots"]["A"]["speed"]
    with pytest.raises(CellError) as info:
        parse_cell(doc, "cell.toml", "cell")
    message = str(info.value)
    assert "a number a number" not in message
    assert message == "cell.toml: robots.A.speed: missing; expected a number > 0 mm/s and at most 10000 mm/s"


def test_too_many_samples_says_how_many_and_how_to_fit():
    doc = _slow_doc()
    doc["sample_time"], doc["max_duration"] = 1e-4, 1000.0001
    with pytest.raises(CellError) as info:
        parse_cell(doc, "cell.toml", "cell")
    # 1000.0001 / 1e-4 = 10,000,001 samples: shown whole, not as "1e+07"
    assert "= 10,000,001 samples" in str(info.value) and "1000 s or less" in str(info.value)


def test_control_characters_in_the_name_are_escaped():
    doc = _slow_doc()
    doc["name"] = "bell\x07 esc\x1b[31m cr\r end é"
    assert parse_cell(doc, "cell.toml", "cell").name == "bell\\x07 esc\\x1b[31m cr\\r end é"


@pytest.mark.parametrize("key, longest", [("name", 200), ("model", 64)])
def test_long_strings_are_refused_and_echoed_short(key, longest):
    doc = _slow_doc()
    value = "z" * 1_000_000
    (doc["robots"]["A"] if key == "model" else doc)[key] = value
    with pytest.raises(CellError) as info:
        parse_cell(doc, "cell.toml", "cell")
    message = str(info.value)
    assert f"expected at most {longest} characters, got 1000000" in message
    assert len(message) < 300  # 60 characters of the value, not a million


def test_a_name_at_its_length_limit_is_kept():
    doc = _slow_doc()
    doc["name"] = "n" * 200
    assert parse_cell(doc, "cell.toml", "cell").name == "n" * 200


def test_a_cell_nested_thousands_deep_is_a_cell_error(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text(SLOW.read_text(encoding="utf-8").replace(
        'name = "slow-pair"', 'name = "slow-pair"\nx = ' + "[" * 5000 + "]" * 5000), encoding="utf-8")
    with pytest.raises(CellError, match="nested too deeply"):
        load_cell(path)


def test_special_and_huge_files_are_refused_before_reading(tmp_path):
    import os

    fifo = tmp_path / "cell.toml"
    os.mkfifo(fifo)  # no writer: an ordinary open would block for ever
    with pytest.raises(CellError, match="is a FIFO .named pipe., not a regular file"):
        load_cell(fifo)
    with pytest.raises(CellError, match="is a device, not a regular file"):
        load_cell("/dev/zero")
    big = tmp_path / "big.toml"
    big.write_bytes(SLOW.read_bytes() + b"#" * 1_000_000)
    with pytest.raises(CellError, match="larger than 1,000,000 bytes"):
        load_cell(big)


def test_a_non_utf8_file_name_gives_an_escaped_default_name(tmp_path):
    import os

    path = os.path.join(os.fsencode(tmp_path), b"caf\xe9.toml")
    with open(path, "wb") as f:
        f.write(SLOW.read_bytes().replace(b'name = "slow-pair"\n', b""))
    cell = load_cell(os.fsdecode(path))
    assert cell.name == "caf\\udce9"  # printable and encodable, as plots and AS files need
    cell.name.encode("utf-8")
    cell.path.encode("utf-8")


def test_work_estimate_by_hand():
    from coordmotion.planner.cell import estimate_work

    doc = _slow_doc()  # 0.01 s, max_duration 600 s (default), both 20 mm at 5 mm/s
    work = estimate_work(parse_cell(doc, "cell.toml", "cell"))
    assert (work.samples, work.dense_points) == (60001, 0)  # 600 / 0.01 + 1; 0.05 mm steps: no densify
    doc["robots"]["A"]["speed"] = 1000.0  # 10 mm per sample: the repair path is 10 times denser
    work = estimate_work(parse_cell(doc, "cell.toml", "cell"))
    # the motion lasts as long as B's: 20 mm / 5 mm/s = 4 s = 400 samples (+1), times 10
    assert (work.samples, work.dense_points, work.step_mm) == (60001, 4010, 10.0)


def test_a_speed_too_coarse_for_the_sample_time_is_refused(tmp_path):
    text = SLOW.read_text(encoding="utf-8").replace("sample_time = 0.01", "sample_time = 0.1")
    fine, coarse = tmp_path / "fine.toml", tmp_path / "coarse.toml"
    fine.write_text(text.replace("speed = 5.0", "speed = 2000.0", 1), encoding="utf-8")  # 200 mm a sample
    coarse.write_text(text.replace("speed = 5.0", "speed = 2000.5", 1), encoding="utf-8")  # 200.05 mm
    assert load_cell(fine).robots["A"].speed == 2000.0
    with pytest.raises(CellError) as info:
        load_cell(coarse)
    assert ": robots.A.speed: expected at most 200 mm of TCP motion per sample" in str(info.value)
    assert "2000 mm/s or less" in str(info.value)


def test_work_over_the_budget_names_the_keys_and_the_numbers(tmp_path):
    # 900 s at 1e-4 s: 9,000,001 samples at 2.5 KB each = 21.0 GiB, over any budget (at most 4 GiB)
    path = tmp_path / "long.toml"
    path.write_text(SLOW.read_text(encoding="utf-8").replace(
        "sample_time = 0.01", "sample_time = 0.0001\nmax_duration = 900.0"), encoding="utf-8")
    with pytest.raises(CellError) as info:
        load_cell(path)
    message = str(info.value)
    assert ": max_duration: the cell asks for 9,000,001 samples (max_duration 900 s / sample_time 0.0001 s)" in message
    assert "21.0 GB" in message and "expected at most" in message  # 9,000,001 * 2500 B / 2**30


# --- goals that change the object's length -----------------------------------------------------


def test_goals_that_change_the_objects_length_are_an_input_error():
    data = _paper_data()
    # by hand: the starts are |(800, -600, 0)| = 1000 mm apart; A's goal (300, 500, 100), B's
    # (300, 1700, 100) + b_in_a = (1100, 1100, 100): |(800, 600, 0)| = 1000 mm. Moving B's goal
    # 3 mm along +x of ZA makes it |(803, 600, 0)| = 1002.4016 mm: 2.402 mm over, tolerance 2 mm.
    data["robots"]["B"]["goal"] = [303.0, 1700.0, 100.0, 0.0]
    with pytest.raises(CellError) as err:
        parse_cell(data, "c.toml", "c")
    message = str(err.value)
    assert message.startswith("c.toml: robots.B.goal: the goals are 1002.402 mm apart")
    assert "the starts 1000.000 mm" in message and "+2.402 mm" in message
    assert "distance_tolerance = 2 mm" in message


def test_goals_within_the_distance_tolerance_are_accepted():
    data = _paper_data()
    data["robots"]["B"]["goal"] = [302.0, 1700.0, 100.0, 0.0]  # |(802, 600, 0)| = 1001.6007 mm: 1.6 mm
    parse_cell(data, "c.toml", "c")
    data["distance_tolerance"] = 1.5
    with pytest.raises(CellError, match=r"robots\.B\.goal: .* by \+1\.601 mm"):
        parse_cell(data, "c.toml", "c")
