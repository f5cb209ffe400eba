"""The online governor on every bundled cell: the online rows alone meet the velocity and
acceleration limits, rest before and after included, and both goals are reached."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coordmotion.planner.cell import load_cell
from coordmotion.planner.governor import OVERRIDE_RATE
from coordmotion.planner.online import OnlineStepper

ROOT = Path(__file__).resolve().parents[2]
CELLS = sorted((ROOT / "cells").glob("*.toml"))


@pytest.mark.parametrize("path", CELLS, ids=[p.stem for p in CELLS])
def test_governed_online_rows_meet_velocity_and_acceleration_limits(path):
    cell = load_cell(path)
    stepper = OnlineStepper(cell, governor=True)
    rows, overrides = [stepper.first[2]], [0.0]
    while True:
        c = stepper.cycle()
        rows.append(c.joints)
        overrides.append(c.override)
        if c.done or c.t > 2 * cell.max_duration:
            break
    assert c.done
    q = np.array(rows)
    dt = cell.sample_time
    pad = np.concatenate([q[:1], q[:1], q, q[-1:], q[-1:]])  # at rest before and after
    v = np.diff(pad, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    vmax = np.concatenate([cell.robots[n].limits.velocity for n in "AB"])
    amax = np.concatenate([cell.robots[n].limits.acceleration for n in "AB"])
    assert (np.abs(v) <= vmax).all()
    assert (np.abs(a) <= amax).all()
    # the override changed by at most OVERRIDE_RATE * dt per cycle, from 0 (rest)
    assert np.abs(np.diff(overrides)).max() <= OVERRIDE_RATE * dt * (1 + 1e-12)
    for name, tcp in (("A", c.tcp_a_in_za), ("B", c.tcp_b_in_zb)):
        assert np.linalg.norm(np.array(tcp[:3]) - cell.robots[name].goal) < 0.01
