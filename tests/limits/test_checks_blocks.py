"""check_program in blocks of rows gives the findings of one whole-program pass.

The reference is written here from the spec's rules over the whole program at once (the
padded program, np.diff three times, the first time and the row of the worst excess per column
and kind): a second route, not the blocked code. Programs are longer than several blocks and
the breaks are placed on both sides of block edges, at the first and the last rows and in the
rest after the program.
"""

import numpy as np
import pytest

import coordmotion.limits.checks as checks
from coordmotion.limits.checks import PairLimits, check_program
from coordmotion.limits.models import ZD130S
from coordmotion.limits.tolerances import LIMIT_RELATIVE_SLACK

D = ZD130S.default_limits


def whole_program(q: np.ndarray, limits: PairLimits, dt: float) -> dict:
    """{(column, kind): (t_first, peak, limit)} by the spec's rules over the whole array."""
    pad = np.concatenate([np.repeat(q[:1], 3, axis=0), q, np.repeat(q[-1:], 3, axis=0)])
    v = np.diff(pad, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    j = np.diff(a, axis=0) / dt
    out = {}
    below, above = limits.position_min - q, q - limits.position_max
    excess = np.maximum(below, above)
    for c in range(8):
        if (excess[:, c] > 0).any():
            k = int(np.argmax(excess[:, c]))
            bound = limits.position_min[c] if below[k, c] > 0 else limits.position_max[c]
            out[(c, "position")] = (int(np.argmax(excess[:, c] > 0)) * dt, q[k, c], bound)
    slack = 1.0 + LIMIT_RELATIVE_SLACK
    for kind, values, limit in (("velocity", v[2:], limits.velocity),
                                ("acceleration", a[1:], limits.acceleration), ("jerk", j, limits.jerk)):
        ratio = np.abs(values) / (limit * slack)
        for c in range(8):
            over = ratio[:, c] > 1.0
            if over.any():
                k = int(np.argmax(ratio[:, c]))
                out[(c, kind)] = (int(np.argmax(over)) * dt, abs(values[k, c]), limit[c])
    return out


def as_table(found) -> dict:
    return {("AB".index(v.robot) * 4 + v.joint - 1, v.kind): (v.t_first, v.peak, v.limit) for v in found}


@pytest.fixture(scope="module")
def limits() -> PairLimits:
    both = lambda key: np.concatenate([getattr(D, key)] * 2).astype(float)
    jerk = np.full(8, np.inf)
    jerk[[2, 6]] = 5e4  # A.jt3 and B.jt3 have a jerk limit, the rest none
    return PairLimits(both("position_min"), both("position_max"), both("velocity"), both("acceleration"), jerk)


def smooth_program(rows: int, dt: float) -> np.ndarray:
    t = np.arange(rows)[:, None] * dt
    return 20.0 * np.sin(0.5 * t + np.arange(8)) + 5.0 * np.arange(8)


def test_blocks_smaller_than_the_program(limits):
    # the test is about crossing blocks: make sure this program spans several
    assert checks.CHECK_BLOCK_ROWS * 3 < 7000


@pytest.mark.parametrize("edge_shift", [-2, -1, 0, 1, 2, 3])
def test_breaks_at_block_edges(limits, edge_shift):
    dt, rows = 0.004, 7000
    q = smooth_program(rows, dt)
    edge = checks.CHECK_BLOCK_ROWS + edge_shift
    q[edge:, 1] += 1.0            # A.jt2: a 1 deg step right at a block edge (v, a, j there)
    q[2 * checks.CHECK_BLOCK_ROWS - 1:, 6] += 0.01  # B.jt3: a small step (jerk only) at the next edge
    q[3 * checks.CHECK_BLOCK_ROWS + 5:, 6] += 0.05  # ... and a worse one two blocks on: the peak
    q[5000:5100, 3] = 400.0        # A.jt4 over its range for 100 rows
    found = check_program(q, limits, dt)
    expected = whole_program(q, limits, dt)
    assert set(as_table(found)) == set(expected)
    for key, (t, peak, limit) in as_table(found).items():
        assert (t, peak, limit) == expected[key], key  # the same floats, not close ones
    # by hand: a step D gives jerk D/dt^3, -2 D/dt^3, D/dt^3, so the worst B.jt3 jerk is the
    # larger step's 2 * 0.05 / dt^3, two blocks after the first breach (the start's velocity step)
    assert expected[(6, "jerk")][1] == pytest.approx(2 * 0.05 / dt**3, rel=1e-3)


def test_program_ends_with_a_step_in_the_rest_after_it(limits):
    # the last row is far from the one before: the rest after the program (times M .. M+2) breaks
    dt = 0.001
    rows = 2 * checks.CHECK_BLOCK_ROWS - 2  # the rest after the program falls across a block edge
    q = smooth_program(rows, dt) * 0.0
    q[-1, 0] = 0.5
    found = as_table(check_program(q, limits, dt))
    assert found == whole_program(q, limits, dt)
    # by hand: v = 0.5 / dt at the last row, a = -0.5 / dt^2 one row later (the rest)
    assert found[(0, "velocity")][:2] == ((rows - 1) * dt, 0.5 / dt)
    assert found[(0, "acceleration")][1] == pytest.approx(0.5 / dt**2)


@pytest.mark.parametrize("rows", [1, 2, 3, 4, checks.CHECK_BLOCK_ROWS - 3, checks.CHECK_BLOCK_ROWS + 1])
def test_short_programs(limits, rows):
    rng = np.random.default_rng(rows)
    q = np.cumsum(rng.normal(0.0, 0.3, (rows, 8)), axis=0)
    assert as_table(check_program(q, limits, 0.002)) == whole_program(q, limits, 0.002)


def test_random_long_programs(limits):
    rng = np.random.default_rng(7)
    for rows in (5000, 9001):
        q = np.cumsum(rng.normal(0.0, 0.02, (rows, 8)), axis=0) * 50.0
        expected = whole_program(q, limits, 0.001)
        assert expected  # the random walk breaks limits, so the comparison is not empty
        assert as_table(check_program(q, limits, 0.001)) == expected
