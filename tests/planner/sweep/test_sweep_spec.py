"""planner.sweep.spec and grid: the sweep file validated like a cell, the grid in grid order.

The base cell here is cells/paper_table2.toml (only parsed, never planned), copied next to the
sweep file so the sweep's relative ``cell`` path is exercised.
"""

from __future__ import annotations

import shutil
import tomllib
from pathlib import Path

import pytest

from coordmotion.planner.cell import CellError, parse_cell
from coordmotion.planner.sweep.grid import points
from coordmotion.planner.sweep.spec import MAX_POINTS, load_sweep
from tests.helpers import ROOT

PAPER = ROOT / "cells" / "paper_table2.toml"


@pytest.fixture()
def folder(tmp_path: Path) -> Path:
    shutil.copy(PAPER, tmp_path / "base.toml")
    return tmp_path


def sweep_file(folder: Path, body: str, cell: str = "base.toml") -> Path:
    path = folder / "sweep.toml"
    path.write_text(f'cell = "{cell}"\n' + body, encoding="utf-8")
    return path


def error_of(path: Path) -> str:
    with pytest.raises(CellError) as info:
        load_sweep(path)
    return str(info.value)


def test_from_to_steps_are_evenly_spaced_with_both_ends(folder):
    s = load_sweep(sweep_file(folder, '[[axis]]\nkey = "robots.B.speed"\nfrom = 10\nto = 20\nsteps = 5\n'))
    assert s.axes[0].values == (10.0, 12.5, 15.0, 17.5, 20.0)  # 10 + k (20 - 10) / 4


def test_grid_order_varies_the_last_axis_fastest_and_puts_values_into_the_cell(folder):
    s = load_sweep(sweep_file(folder, (
        '[[axis]]\nkey = "robots.B.task_frame[0]"\nvalues = [1700.0, 1900.0]\n'
        '[[axis]]\nkey = "robots.B.speed"\nvalues = [5, 15, 25]\n')))
    grid = points(s)
    assert [p.values for p in grid] == [(1700.0, 5.0), (1700.0, 15.0), (1700.0, 25.0),
                                       (1900.0, 5.0), (1900.0, 15.0), (1900.0, 25.0)]
    base = tomllib.loads(PAPER.read_text(encoding="utf-8"))
    cell = parse_cell(grid[4].cell_data, "p", "p")
    assert cell.robots["B"].task_in_base[0] == 1900.0
    assert cell.robots["B"].speed == 15.0
    assert list(cell.robots["B"].task_in_base[1:]) == base["robots"]["B"]["task_frame"][1:]
    assert s.cell_data == base  # the base data is never changed by putting values in


def test_a_key_left_to_its_default_can_be_swept(folder):
    # distance_tolerance defaults to 2 mm; the paper cell sets no limits table: the model's
    # velocity row (130, 130, 130, 300 deg/s) is written out with only JT2's entry swept.
    text = PAPER.read_text(encoding="utf-8").replace("distance_tolerance = 2.0\n", "")
    (folder / "base.toml").write_text(text, encoding="utf-8")
    s = load_sweep(sweep_file(folder, (
        '[[axis]]\nkey = "distance_tolerance"\nvalues = [1.0, 3.0]\n'
        '[[axis]]\nkey = "robots.B.limits.velocity[1]"\nvalues = [100.0]\n')))
    cell = parse_cell(points(s)[1].cell_data, "p", "p")
    assert cell.distance_tolerance == 3.0
    assert list(cell.robots["B"].limits.velocity) == [130.0, 100.0, 130.0, 300.0]
    assert list(cell.robots["A"].limits.velocity) == [130.0, 130.0, 130.0, 300.0]


@pytest.mark.parametrize("key, expected", [
    ("robots.B.task_frme[0]", "did you mean 'task_frame'"),
    ("robot.B.speed", "did you mean 'robots'"),
    ("robots.C.speed", "robots.C is not in the cell; expected one of A, B"),
    ("robots.B.task_frame", "is a list of 4; expected one number"),
    ("robots.B.task_frame[4]", "has 4 values; expected an index from 0 to 3"),
    ("robots.B.model", "expected a number"),
    ("robots.B.limits.jerk[0]", "not set in the cell file and has no default"),  # no model jerk limit
    ("robots.B.task_in_base[0]", "did you mean 'task_frame'"),  # the parsed name, not the file's
    ("robots.B.speed[0]", "is not a list"),
    ("robots.B.limits.velcity[0]", "did you mean 'velocity'"),  # misspelt under a default table
    ("robots.B.limits.velocity[7]", "has 4 values; expected an index from 0 to 3"),
    ("max_duraton", "did you mean 'max_duration'"),
    ("robots.B.limits.velocity", "is a list of 4; expected one number"),  # a default list
    ("robots..speed", "is not a key path"),
])
def test_a_bad_key_path_names_the_file_the_axis_and_what_was_expected(folder, key, expected):
    path = sweep_file(folder, f'[[axis]]\nkey = "{key}"\nvalues = [1.0]\n')
    message = error_of(path)
    assert message.startswith(f"{path}: axis[0].key: ")
    assert expected in message


@pytest.mark.parametrize("axis, where, expected", [
    ("from = 0\nto = 1\nsteps = 1", "axis[0].steps", "whole number from 2"),
    ("from = 0\nto = 1\nsteps = 2.5", "axis[0].steps", "whole number from 2"),
    ("from = 0\nto = 1\nsteps = true", "axis[0].steps", "a boolean"),
    ("from = 0\nto = 1", "axis[0].steps", "missing"),
    ("from = 1\nto = 1\nsteps = 3", "axis[0].to", "other than from"),
    ("from = nan\nto = 1\nsteps = 3", "axis[0].from", "finite"),
    ("values = []", "axis[0].values", "non-empty list"),
    ("values = [1, 1]", "axis[0].values", "distinct"),
    ("values = [1, 'x']", "axis[0].values[1]", "expected a number"),
    ("values = [1]\nsteps = 3", "axis[0]", "either values or from/to/steps"),
    ("value = [1]", "axis[0].value", "did you mean 'values'"),
])
def test_bad_values_name_the_key_and_what_was_expected(folder, axis, where, expected):
    path = sweep_file(folder, f'[[axis]]\nkey = "robots.B.speed"\n{axis}\n')
    message = error_of(path)
    assert message.startswith(f"{path}: {where}: ")
    assert expected in message


def test_sweep_file_mistakes(folder):
    assert "axes: unknown key; did you mean 'axis'" in error_of(sweep_file(folder, '[[axes]]\nkey = "x"\n'))
    assert "axis: expected one or more [[axis]] tables" in error_of(sweep_file(folder, ""))
    missing = error_of(sweep_file(folder, '[[axis]]\nkey = "robots.B.speed"\nvalues = [1]\n', cell="nope.toml"))
    assert missing.startswith(f"{folder / 'sweep.toml'}: cell: ") and "nope.toml: no such file" in missing
    twice = ('[[axis]]\nkey = "robots.B.speed"\nvalues = [1]\n') * 2
    assert "axis[1].key: 'robots.B.speed' is already axis[0]" in error_of(sweep_file(folder, twice))


def test_an_invalid_base_cell_is_an_error_of_the_sweep_file(folder):
    text = PAPER.read_text(encoding="utf-8").replace("speed = 10.0", "sped = 10.0")
    (folder / "base.toml").write_text(text, encoding="utf-8")
    message = error_of(sweep_file(folder, '[[axis]]\nkey = "robots.B.speed"\nvalues = [1]\n'))
    assert "cell: the base cell is not valid" in message and "did you mean 'speed'" in message


def test_the_grid_size_is_bounded(folder):
    side = int(MAX_POINTS ** 0.5) + 1  # side * side > MAX_POINTS
    body = (f'[[axis]]\nkey = "robots.B.speed"\nfrom = 1\nto = 2\nsteps = {side}\n'
            f'[[axis]]\nkey = "robots.A.speed"\nfrom = 1\nto = 2\nsteps = {side}\n')
    assert f"the grid has {side * side} points; expected at most {MAX_POINTS}" in error_of(sweep_file(folder, body))
