"""The generator's batch form (planner.generator.run_batch) against its online form, bit for bit.

The online route is :meth:`CoordinatedGenerator.step` called once a cycle, with the rows read
from its attributes, as a control loop would; the batch route must give the same floats exactly
(``==`` on every column, not a tolerance), stop on the same cycle, and leave the generator in the
same state, so raw.csv does not depend on which form ran.
"""

import math
from array import array

import numpy as np
import pytest

from coordmotion.planner.cell import load_cell
from coordmotion.planner.generator import CoordinatedGenerator, RobotMotion, motions_in_za, run_batch
from coordmotion.planner.raw import generate_raw, max_steps


def online_rows(motions, dt: float, steps: int) -> tuple[np.ndarray, CoordinatedGenerator, bool]:
    """Rows 1.. of the run by stepping the online generator; True if |dl| reached l0 (or NaN)."""
    gen = CoordinatedGenerator(*motions, dt)
    rows = []
    while not gen.done and gen.k < steps:
        gen.step()
        if not abs(gen.dl) < gen.l0:
            return np.array(rows).reshape(-1, 9), gen, True
        rows.append((*gen.a, gen.gamma_a, *gen.b, gen.gamma_b, gen.dl))
    return np.array(rows).reshape(-1, 9), gen, False


def batch_rows(motions, dt: float, steps: int, chunk: int) -> tuple[np.ndarray, CoordinatedGenerator, bool]:
    gen = CoordinatedGenerator(*motions, dt)
    rows = array("d")
    blew_up = False
    while not gen.done and gen.k < steps and not blew_up:
        blew_up = run_batch(gen, min(chunk, steps - gen.k), gen.l0, rows)
    return np.frombuffer(rows).reshape(-1, 9), gen, blew_up


def random_motions(seed: int) -> tuple[tuple[RobotMotion, RobotMotion], float]:
    """Seeded pairs, some settling, some turning through the +-180 deg wrap, some diverging."""
    rng = np.random.default_rng(seed)
    a0 = tuple(float(v) for v in rng.uniform(-300, 300, 3))
    b0 = tuple(float(v) for v in np.asarray(a0) + rng.uniform(-900, 900, 3))
    ga = tuple(float(v) for v in np.asarray(a0) + rng.uniform(-200, 200, 3))
    gb = tuple(float(v) for v in np.asarray(b0) + rng.uniform(-200, 200, 3))
    if seed % 3 == 1:  # a rigid translation at one speed: the run settles and ends
        gb = tuple(float(v) for v in np.asarray(ga) + (np.asarray(b0) - np.asarray(a0)))
    dt = float(rng.choice([1e-3, 4e-3, 2e-2]))
    gain_hi = 150.0 if seed % 3 == 0 else 40.0  # with dt = 2e-2, K dt > 2: diverges
    speed = float(rng.uniform(20, 150))
    mk = lambda p, g, v: RobotMotion(p, float(rng.uniform(-180, 180)), g, v,
                                     float(rng.uniform(0, gain_hi)), float(rng.uniform(0.05, 0.5)))
    speed_b = speed if seed % 3 == 1 else float(rng.uniform(20, 150))
    return (mk(a0, ga, speed), mk(b0, gb, speed_b)), dt


def assert_same(online, batch) -> None:
    rows_o, gen_o, blew_o = online
    rows_b, gen_b, blew_b = batch
    assert blew_o == blew_b
    assert rows_o.shape == rows_b.shape
    assert np.array_equal(rows_o, rows_b, equal_nan=True)  # bit for bit, not within a tolerance
    for name in ("a", "b", "gamma_a", "gamma_b", "dl", "k", "t", "done"):
        assert getattr(gen_o, name) == getattr(gen_b, name), name
    for ro, rb in ((gen_o.robot_a, gen_b.robot_a), (gen_o.robot_b, gen_b.robot_b)):
        for slot in ("p", "i", "_u", "_heading", "gamma", "dl", "at_goal"):
            assert getattr(ro, slot) == getattr(rb, slot), slot


@pytest.fixture(scope="module")
def paper_cell(paper_cell_path):
    return load_cell(paper_cell_path)


@pytest.fixture(scope="module")
def paper_online(paper_cell):
    return online_rows(motions_in_za(paper_cell), paper_cell.sample_time, max_steps(paper_cell))


def test_paper_cell_batch_rows_equal_online_rows(paper_cell, paper_online):
    batch = batch_rows(motions_in_za(paper_cell), paper_cell.sample_time, max_steps(paper_cell), 4096)
    assert_same(paper_online, batch)
    assert paper_online[1].done and len(paper_online[0]) > 20000  # the whole paper run, to its end


def test_paper_cell_chunk_size_changes_nothing(paper_cell, paper_online):
    # a chunk boundary in the middle of the run must not reset or skip any state
    batch = batch_rows(motions_in_za(paper_cell), paper_cell.sample_time, max_steps(paper_cell), 997)
    assert_same(paper_online, batch)


def test_generate_raw_rows_are_the_online_generator_rows(paper_cell, paper_online):
    raw = generate_raw(paper_cell)
    rows = paper_online[0]
    tcp = raw.trajectory.tcp
    assert np.array_equal(tcp[1:, :4], rows[:, :4])
    assert np.array_equal(tcp[1:, 4:7], rows[:, 4:7] - paper_cell.b_in_a)  # B in ZB, as raw.csv
    assert np.array_equal(tcp[1:, 7], rows[:, 7])
    assert np.array_equal(raw.trajectory.distance_change[1:], rows[:, 8])


@pytest.mark.parametrize("seed", range(12))
def test_seeded_random_pairs_batch_equals_online(seed):
    motions, dt = random_motions(seed)
    steps = min(int(30.0 / dt), 8000)
    online = online_rows(motions, dt, steps)
    assert_same(online, batch_rows(motions, dt, steps, 1 + seed * 311))


def test_random_pairs_cover_settling_and_diverging_runs():
    # the seeded cases above are only worth something if they reach both ends of the loop
    outcomes = set()
    for seed in range(12):
        motions, dt = random_motions(seed)
        _, gen, blew = online_rows(motions, dt, min(int(30.0 / dt), 8000))
        outcomes.add("diverged" if blew else "done" if gen.done else "capped")
    assert {"diverged", "done"} <= outcomes

