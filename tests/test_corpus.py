"""The evaluation corpus (benchmarks/corpus.py): a function of its seed, valid cells in every
family, other cells for another seed. The evaluation itself is a benchmark (benchmarks/evaluate.py):
planning one cell per family takes minutes, far over this suite's budget."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from benchmarks.corpus import FAMILIES, JERK_LIMITS, corpus, draw_cell, main
from benchmarks.optimum import rest_to_rest_s
from coordmotion.planner.cell import load_cell

SEED = 5  # any: nothing is tuned on it


@pytest.fixture(scope="module")
def cells():
    return corpus(SEED, 1)


def test_the_corpus_is_a_function_of_its_seed(cells):
    some = FAMILIES[::4]  # a redraw of a few families is enough to see it
    again = corpus(SEED, 1, some)
    assert [c.text for c in again] == [c.text for c in cells if c.family in some]
    # cell i of a family does not depend on how many are drawn
    assert draw_cell(SEED, "brisk", 1).text == corpus(SEED, 2, ("brisk",))[1].text


def test_another_seed_gives_other_cells(cells):
    some = FAMILIES[1::4]
    other = corpus(SEED + 1, 1, some)
    mine = [c for c in cells if c.family in some]
    assert len(other) == len(mine) and all(a.text != b.text for a, b in zip(mine, other))


def test_every_family_yields_cells_the_loader_accepts(cells, tmp_path):
    assert [c.family for c in cells] == list(FAMILIES)
    assert main([str(SEED), "1", str(tmp_path)]) == 0
    for c in cells:
        path = tmp_path / f"{c.name}.toml"
        assert path.read_text() == c.text
        assert f"seed {SEED}" in c.text.splitlines()[0] and f"s{SEED}" in path.name
        cell = load_cell(path)  # the project's loader, from the file
        assert cell.name == c.name


def test_each_family_is_what_its_name_says(cells):
    by = {c.family: tomllib.loads(c.text) for c in cells}
    for family, data in by.items():
        dt = data["sample_time"]
        if family[-3:] in ("1ms", "2ms", "4ms"):
            assert math.isclose(dt, int(family[-3]) / 1000.0)
        jerk = data["robots"]["A"].get("limits", {}).get("jerk")
        assert jerk == JERK_LIMITS.get(family.split("-")[0])
    assert by["tight-tolerance"]["distance_tolerance"] <= 0.05
    assert {o["name"] for o in by["obstacle-across"]["obstacles"]} == {"post"}
    assert "part" in by["part-near-obstacle"] and "part" in by["obstacle-across"]


def test_the_rest_to_rest_bound_by_hand():
    # trapezoid: 100 deg at v 50, a 100: ramps of 0.5 s cover 25 deg, cruise 75 deg in 1.5 s
    assert math.isclose(rest_to_rest_s(100.0, 50.0, 100.0, math.inf), 2.5)
    # triangle: 1 deg at a 100: t = 2 sqrt(d / a) = 0.2 s
    assert math.isclose(rest_to_rest_s(1.0, 50.0, 100.0, math.inf), 0.2)
    # pure jerk (v, a not reached): d = j T^3 / 32, T = (32 d / j)^(1/3)
    assert math.isclose(rest_to_rest_s(1e-3, 50.0, 100.0, 1000.0), (32e-3 / 1000.0) ** (1 / 3), rel_tol=1e-9)
    # all three: v 10, a 100, j 1000: ramp to 10 in 0.1 + 0.1 s covers 10 * 0.2 = 2 deg both ways
    assert math.isclose(rest_to_rest_s(12.0, 10.0, 100.0, 1000.0), 0.2 + 1.2)
    assert np.isclose(rest_to_rest_s(-12.0, 10.0, 100.0, 1000.0), 1.4)


def test_the_evaluation_of_a_tiny_cell(tmp_path):
    # one cell end to end through benchmarks/evaluate.py's per-cell work, in this process: both
    # robots 30 mm along x at 100 mm/s; the program is the raw straight line re-timed, so it is a
    # go, meets its re-check, stays at its programmed speed and is at its own optimum
    from benchmarks.evaluate import EvalTask, evaluate_cell
    from tests.helpers import tiny_cell_text

    task = EvalTask(0, 0, "plain-2ms", "tiny", tiny_cell_text(), str(tmp_path), nlp=False, online=False)
    row = evaluate_cell(task)
    assert row["verdict"] == "go" and row["first_principles"] == [], row
    assert row["off_raw_path_share"] == 0.0
    assert 0.99 <= row["pace_use"] <= 1.002  # at its programmed speed most of the way
    # 30 mm at 100 mm/s is 0.3 s at the cap, plus what the 400 deg/s^2 limits add at both ends
    assert 0.3 < row["optimum_s"] <= row["duration_s"] <= 1.02 * row["optimum_s"]
