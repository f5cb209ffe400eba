"""The online governor: on every bundled cell, on the paper's layout at brisk speeds and on seeded
random cells the governed online rows alone meet the velocity and acceleration limits (finite
differences at the period, rest before and after, computed here), both goals are reached, the
object's length written is the start distance, and the run is not much longer than ``plan``'s
offline program for the same cell (planned here)."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from benchmarks.online_governor_bench import random_plain
from coordmotion.planner.cell import load_cell, parse_cell
from coordmotion.planner.governor import CHECK_MARGIN, PLAN_MARGIN, Governor
from coordmotion.planner.online import OnlineStepper
from coordmotion.planner.pipeline import plan
from tests.helpers import PAPER_CELL, fd

ROOT = Path(__file__).resolve().parents[2]
CELLS = sorted((ROOT / "cells").glob("*.toml"))
#: Governed online / offline program: the bound the governor keeps on brisk and plain cells.
ONLINE_OVER_OFFLINE = 1.3


def governed(cell) -> tuple[np.ndarray, list]:
    """The governed run to its end: joint rows (rest row first) and the cycles."""
    stepper = OnlineStepper(cell, governor=True)
    rows, cycles = [stepper.first[2]], []
    while not cycles or not (cycles[-1].done or cycles[-1].t > 2 * cell.max_duration):
        cycles.append(stepper.cycle())
        rows.append(cycles[-1].joints)
    kinds = {f.kind for f in stepper.violations()}
    assert not kinds & {"velocity", "acceleration"}, kinds  # its own checks agree with the FD below
    return np.array(rows), cycles


def assert_within_limits(cell, rows: np.ndarray, cycles: list) -> None:
    assert cycles[-1].done
    v, a, _ = fd(rows, cell.sample_time)  # at rest before and after
    vmax = np.concatenate([cell.robots[n].limits.velocity for n in "AB"])
    amax = np.concatenate([cell.robots[n].limits.acceleration for n in "AB"])
    assert (np.abs(v) <= vmax).all(), (np.abs(v) / vmax).max()
    assert (np.abs(a) <= amax).all(), (np.abs(a) / amax).max()
    last = cycles[-1]
    for name, tcp in (("A", last.tcp_a_in_za), ("B", last.tcp_b_in_zb)):
        assert np.linalg.norm(np.array(tcp[:3]) - cell.robots[name].goal) < 0.01
    # the length written, from the poses: the start distance (each raw sample moved onto it)
    a = np.array([c.tcp_a_in_za[:3] for c in cycles])
    b = np.array([c.tcp_b_in_zb[:3] for c in cycles]) + cell.b_in_a
    assert np.abs(np.linalg.norm(b - a, axis=1) - cell.initial_distance_mm).max() <= min(0.01, cell.distance_tolerance)


@pytest.mark.parametrize("path", CELLS, ids=[p.stem for p in CELLS])
def test_governed_online_rows_meet_velocity_and_acceleration_limits(path):
    cell = load_cell(path)
    stepper = OnlineStepper(cell, governor=True)
    rows, cycles = [stepper.first[2]], []
    while not cycles or not (cycles[-1].done or cycles[-1].t > 2 * cell.max_duration):
        cycles.append(stepper.cycle())
        rows.append(cycles[-1].joints)
    assert_within_limits(cell, np.array(rows), cycles)
    # the time scale (raw samples a cycle) starts from rest and never runs backward
    assert cycles[0].time_scale <= 1.0 and min(c.time_scale for c in cycles) >= 0.0
    assert all(0.0 <= c.override <= 1.0 and c.overrides == (c.override, c.override) for c in cycles)


# --- the re-timing alone, on a path timed by hand --------------------------------------------------

def trapezoid_s(distance: float, v: float, a: float) -> float:
    """Rest-to-rest minimum time of a double integrator over ``distance`` under |v|, |a| limits."""
    return distance / v + v / a if distance >= v * v / a else 2.0 * math.sqrt(distance / a)


def test_a_straight_joint_motion_is_retimed_like_a_trapezoid():
    """One joint moving 0.05 deg per raw sample for 2000 samples (100 deg, the raw run at 50 deg/s)
    and no TCP motion (no pace cap): the governor's rows meet the limits by finite differences,
    start and end on the raw rows, and take between the true limits' trapezoid (1.25 s) and the
    trapezoid of the shares it plans with (velocity CHECK_MARGIN, acceleration PLAN_MARGIN)."""
    dt, vmax, amax, step_deg, samples = 0.001, 100.0, 400.0, 0.05, 2000
    gov = Governor([vmax] * 8, [amax] * 8, (100.0, 100.0), dt)
    still = ((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))
    raw = lambda k: (k * step_deg,) + (0.0,) * 7
    fed = 0
    gov.append(raw(0), still)
    rows, v = [raw(0)], [0.0] * 8
    while not gov.done and len(rows) < 10 * samples:
        while gov.wanted() and fed < samples:
            fed += 1
            gov.append(raw(fed), still)
            if fed == samples:
                gov.end()
        gov.advance(rows[-1], v, dt)
        row = gov.at(gov.s)[0]
        v = [(q - q0) / dt for q, q0 in zip(row, rows[-1])]
        rows.append(row)
    assert gov.done and rows[-1] == raw(samples)
    joint = np.array(rows)[:, 0]
    vel, acc, _ = fd(joint[:, None], dt)
    assert np.abs(vel).max() <= vmax and np.abs(acc).max() <= amax
    duration = (len(rows) - 1) * dt
    assert trapezoid_s(100.0, vmax, amax) <= duration
    assert duration <= 1.03 * trapezoid_s(100.0, CHECK_MARGIN * vmax, PLAN_MARGIN * amax) + 0.01


# --- the paper's layout at brisk speeds ----------------------------------------------------------

@pytest.fixture(scope="module", params=[(300.0, 500.0), (500.0, 300.0)], ids=["A300-B500", "A500-B300"])
def brisk(request):
    """cells/paper_table2.toml with brisk programmed speeds (A, B in mm/s) and the 5 mm distance
    tolerance of brisk cells; its offline program and its governed online run."""
    data = tomllib.loads(PAPER_CELL.read_text())
    data["robots"]["A"]["speed"], data["robots"]["B"]["speed"] = request.param
    data["distance_tolerance"] = 5.0
    cell = parse_cell(data, "<brisk paper layout>", "brisk")
    offline = plan(cell)
    assert offline.go
    rows, cycles = governed(cell)
    return cell, offline.program.duration_s, rows, cycles


@pytest.mark.slow
def test_brisk_paper_layout_online_within_its_limits_and_close_to_its_offline_program(brisk):
    cell, offline_s, rows, cycles = brisk
    assert_within_limits(cell, rows, cycles)
    assert max(abs(c.distance_change) for c in cycles) <= cell.distance_tolerance
    # a shared override held to the first robot's braking cap crawled: 1.76 x and 12.8 x
    assert cycles[-1].t <= ONLINE_OVER_OFFLINE * offline_s, (cycles[-1].t, offline_s)


@pytest.mark.slow
def test_the_settling_tail_is_crossed_faster_than_the_raw_run_takes_it(brisk):
    cell, offline_s, _, cycles = brisk
    raw_s = plan(cell).raw.trajectory.duration_s  # the generator's own time, the tail included
    assert cycles[-1].t < raw_s  # the output ran ahead of the generator's own timing somewhere ...
    assert max(c.time_scale for c in cycles) > 1.0  # ... where the raw motion is slower than programmed


# --- seeded random plain cells -------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("seed", [11, 12, 13])
def test_random_plain_cells_online_within_limits_and_close_to_offline(seed):
    data = random_plain(np.random.default_rng(seed))
    data["sample_time"] = 0.004  # coarse: a quarter of the cycles at 1 ms
    cell = parse_cell(data, f"<random plain {seed}>", f"random-{seed}")
    offline = plan(cell)
    if not offline.go:
        pytest.skip(f"seed {seed}: no-go offline, nothing to compare")
    rows, cycles = governed(cell)
    assert_within_limits(cell, rows, cycles)
    assert max(abs(c.distance_change) for c in cycles) <= cell.distance_tolerance
    assert cycles[-1].t <= ONLINE_OVER_OFFLINE * offline.program.duration_s, (cycles[-1].t, offline.program.duration_s)
