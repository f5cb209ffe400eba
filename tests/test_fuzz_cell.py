"""Seeded fuzz over every numeric key of a cell file, nested tables included ([[obstacles]],
geometry, controllers, part, limits, tool, payload): each value replaced by an extreme one
(5e-324 .. 1e308 either sign, negative zero, inf, nan, a 400-digit integer). The loader and the
work estimate either accept the cell or refuse it with one CellError naming the file and the key
path (exit 2), never another exception (exit 3) and never a numpy RuntimeWarning; a few of the
accepted extreme cells then run end to end in a subprocess under a time and a memory bound
(tests/test_hostile.py's harness), exit 0, 1 or 2, with nothing on stderr but the one error line.
"""

from __future__ import annotations

import copy
import random
import resource
import subprocess
import sys
import tomllib
import warnings

import pytest

from coordmotion.planner.cell import CellError, check_work, parse_cell
from coordmotion.planner.sweep.toml_out import dumps
from tests.test_hostile import ROOT, TIMEOUT_S, error_line, tree

SLOW = ROOT / "tests" / "fixtures" / "good" / "slow_pair.toml"
#: The seeds of the loader fuzz and of the end-to-end subset: fixed, so a failure replays.
SEED, RUNS = 21, 4
#: The extreme magnitudes, each also negated; negative zero, the non-finite ones and an integer
#: beyond float64 on top.
MAGNITUDES = (5e-324, 1e-300, 1e-6, 1.0, 1e6, 1e155, 1e308)
SPECIALS = (-0.0, 0.0, float("inf"), float("-inf"), float("nan"), 10**400)
#: Values tried per numeric key (seeded draws from the above).
PER_KEY = 4
#: The memory bound of an end-to-end run (bytes): 1 GB, the issue's bound.
MEMORY_BOUND = 2**30


def _rich_cell() -> dict:
    """The slow pair with every optional table set, so that every numeric key exists."""
    doc = tomllib.loads(SLOW.read_text(encoding="utf-8"))
    doc["clearance"] = 20.0
    doc["distance_tolerance"], doc["max_duration"] = 2.0, 60.0
    doc["part"] = {"width": 100.0, "height": 50.0}
    doc["obstacles"] = [{"name": "pallet", "min": [-3000.0, -3000.0, -2000.0], "max": [-2900.0, -2900.0, -1900.0]}]
    doc["controllers"] = {"A": {"ready_out": 1, "ready_in": 1001, "done_out": 2}}
    for name in "AB":
        robot = doc["robots"][name]
        robot["limits"] = {"position_min": [-180.0, -45.0, -100.0, -360.0], "position_max": [180.0, 95.0, 30.0, 360.0],
                           "velocity": [130.0, 130.0, 130.0, 300.0], "acceleration": [400.0, 400.0, 400.0, 1000.0],
                           "jerk": [4000.0, 4000.0, 4000.0, 10000.0]}
        robot["tool"] = [0.0, 0.0, 150.0, 0.0, 0.0, 0.0]
        robot["payload"] = {"mass": 20.0, "centre_of_gravity": [0.0, 0.0, 80.0]}
        robot["geometry"] = {"upper_arm": 150.0, "flange": 100.0}
    return doc


def _numeric_paths(node, prefix=()) -> list[tuple]:
    """Every path (keys and list indices) to a number in ``node``."""
    if isinstance(node, dict):
        return [p for k, v in node.items() for p in _numeric_paths(v, prefix + (k,))]
    if isinstance(node, list):
        return [p for i, v in enumerate(node) for p in _numeric_paths(v, prefix + (i,))]
    if isinstance(node, (int, float)) and not isinstance(node, bool):
        return [prefix]
    return []


def _key_text(path: tuple) -> str:
    out = ""
    for step in path:
        out += f"[{step}]" if isinstance(step, int) else (f".{step}" if out else step)
    return out


def _with(doc: dict, path: tuple, value) -> dict:
    out = copy.deepcopy(doc)
    target = out
    for step in path[:-1]:
        target = target[step]
    target[path[-1]] = value
    return out


def _cases(seed: int) -> list[tuple[tuple, object]]:
    rng = random.Random(seed)
    values = [m * s for m in MAGNITUDES for s in (1.0, -1.0)] + list(SPECIALS)
    base = _rich_cell()
    return [(path, value) for path in _numeric_paths(base) for value in rng.sample(values, PER_KEY)]


#: Where the rules across keys are named: the goals' distance against the starts', the starts
#: that coincide, an obstacle's min < max, a joint range's min < max, the work estimate.
ACROSS_KEYS = {"robots.B.goal", "robots.B.start", "obstacles[0].max", "robots.A.limits.position_max",
               "robots.B.limits.position_max", "max_duration", "robots.A.speed", "robots.B.speed"} | {
    f"robots.{r}.limits.{k}" for r in "AB" for k in ("velocity", "acceleration", "jerk")}
BASE = _rich_cell()
CASES = _cases(SEED)


def test_the_fuzz_reaches_every_numeric_key_of_every_table():
    paths = {_key_text(p) for p, _ in CASES}
    for key in ("sample_time", "distance_tolerance", "max_duration", "clearance", "frames.b_in_a[2]",
                "part.height", "obstacles[0].min[1]", "controllers.A.ready_in", "robots.B.limits.jerk[3]",
                "robots.A.tool[5]", "robots.A.payload.mass", "robots.B.payload.centre_of_gravity[2]",
                "robots.A.geometry.flange", "robots.B.integral_time", "robots.A.task_frame[3]"):
        assert key in paths, key
    assert len(CASES) == PER_KEY * len(_numeric_paths(BASE)) and len(CASES) >= 300


def test_the_rich_base_cell_is_valid():
    check_work(parse_cell(copy.deepcopy(BASE), "fuzz.toml", "fuzz"))


def test_every_extreme_value_is_accepted_or_refused_at_its_key():
    accepted = 0
    for path, value in CASES:
        doc = _with(BASE, path, value)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a RuntimeWarning (inf * 0, overflow) is a failure here
            try:
                check_work(parse_cell(doc, "fuzz.toml", "fuzz"))
            except CellError as exc:
                message = str(exc)
                key = _key_text(path)
                assert message.startswith("fuzz.toml: ") and "\n" not in message, (key, value, message)
                assert len(message) < 600, (key, value, message)
                # named at the key or its list, or, for a rule across keys, where that rule names it
                named = message.split(": ")[1]
                assert key.startswith(named) or named in ACROSS_KEYS, (key, value, message)
                continue
        accepted += 1
    assert 0 < accepted < len(CASES)  # some extreme values are in range (1.0, -0.0 of a position)


def _limited():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_BOUND, MEMORY_BOUND))


def _accepted_extremes(seed: int, count: int) -> list[tuple[tuple, object]]:
    """``count`` accepted cases whose value is an extreme one (not 1.0 or 0), drawn by ``seed``."""
    out = []
    for path, value in CASES:
        if isinstance(value, float) and abs(value) in (0.0, 1.0):
            continue
        try:
            check_work(parse_cell(_with(BASE, path, value), "fuzz.toml", "fuzz"))
        except CellError:
            continue
        out.append((path, value))
    return random.Random(seed).sample(out, min(count, len(out)))


@pytest.mark.slow
@pytest.mark.parametrize("index", range(RUNS))
def test_accepted_extreme_cells_run_in_bounded_time_and_memory(tmp_path, index):
    path, value = _accepted_extremes(SEED, RUNS)[index]
    cell = tmp_path / "fuzz.toml"
    cell.write_text(dumps(_with(BASE, path, value)), encoding="utf-8")
    before = tree(tmp_path)
    done = subprocess.run([sys.executable, str(ROOT / "cli.py"), "check", "--quiet", cell.name], cwd=tmp_path,
                          capture_output=True, timeout=TIMEOUT_S, preexec_fn=_limited)
    assert done.returncode in (0, 1, 2), (_key_text(path), value, done.stderr[-2000:])
    err = done.stderr.decode("utf-8", "replace")
    if done.returncode == 2:
        error_line(done)
    else:
        assert err == "", (_key_text(path), value, err)  # no RuntimeWarning, no solver chatter
    assert tree(tmp_path) == before
