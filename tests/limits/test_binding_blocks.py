"""program_binding (in blocks of rows) gives binding(joint_uses(...)) to the last bit, block
edges, ties and idle rows included."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coordmotion.limits.binding import binding, joint_uses, program_binding
from coordmotion.limits.checks import PairLimits
from coordmotion.limits.models import ZD130S

DT = 0.004


def _limits(jerk: bool) -> PairLimits:
    lim = ZD130S.default_limits
    if jerk:
        lim = lim.with_overrides({"jerk": [4000.0, 4000.0, 4000.0, 1e4]})
    return PairLimits.of(lim, lim)


def _whole(rows, limits, extra):
    uses = joint_uses(rows, limits, DT)
    uses.update(extra)
    return binding(uses)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("block", [1, 2, 3, 7, 64])
def test_blocks_give_the_whole_program_entries(seed, block):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 300))
    # each joint near its velocity limit (use ~0.9) with noise that puts its acceleration use
    # around 1, so rows are set by velocity, acceleration, jerk, the pace or nothing; at rest in
    # a middle stretch (idle rows)
    vlim = np.tile([130.0, 130.0, 130.0, 300.0], 2)
    velocity = vlim * (0.9 + 0.012 * rng.standard_normal((m, 8)) + rng.uniform(0, 0.12, 8))
    velocity[m // 3: m // 2] = 0.0
    rows = np.cumsum(velocity * DT, axis=0)
    limits = _limits(jerk=bool(seed % 2))
    extra = {(None, None, "pace"): rng.uniform(0.0, 1.2, m)} if seed % 3 else {}
    got = program_binding(rows, limits, DT, extra, block_rows=block)
    assert got == _whole(rows, limits, extra)
    if m > 20:
        assert len(got) >= 2, got  # more than one limit (or none) sets the pace: a real comparison


def test_a_tie_falls_to_the_first_key_in_both_forms():
    rows = np.zeros((50, 8))
    rows[:, 0] = np.arange(50) * 130.0 * DT       # A JT1 at exactly its velocity limit
    rows[:, 4] = rows[:, 0]                       # B JT1 the same: a tie on every moving row
    limits = _limits(jerk=False)
    got = program_binding(rows, limits, DT, block_rows=8)
    assert got == _whole(rows, limits, {})
    assert got[0]["robot"] == "A" and got[0]["joint"] == 1 and got[0]["kind"] == "velocity"
    assert math.isclose(sum(e["share"] for e in got), 1.0, abs_tol=1e-3)
