"""pace_use in blocks of rows equals the whole-program formula to the last bit."""

from __future__ import annotations

import numpy as np
import pytest

from coordmotion.planner.repair import pace


def _whole(paths, dt, path_s, grid_s, raw_speed, programmed):
    piece = np.clip(np.searchsorted(grid_s, path_s, side="right") - 1, 0, grid_s.shape[0] - 2)
    caps = np.maximum(np.asarray(programmed, dtype=float), raw_speed)[piece]
    speed = np.column_stack([np.r_[0.0, np.linalg.norm(np.diff(p, axis=0), axis=1) / dt] for p in paths])
    return (speed / caps).max(axis=1)


@pytest.mark.parametrize("block", [1, 2, 5, 4096])
@pytest.mark.parametrize("seed", range(4))
def test_blocks_equal_the_whole_formula(monkeypatch, block, seed):
    rng = np.random.default_rng(seed)
    m, n = int(rng.integers(2, 200)), int(rng.integers(2, 40))
    paths = [np.cumsum(rng.normal(0.0, 0.3, (m, 3)), axis=0) for _ in range(2)]
    grid_s = np.sort(rng.uniform(0.0, 1.0, n))
    path_s = np.sort(rng.uniform(-0.1, 1.1, m))          # rows before and past the grid included
    raw_speed = rng.uniform(0.0, 300.0, (n - 1, 2))
    monkeypatch.setattr(pace, "PACE_BLOCK_ROWS", block)
    got = pace.pace_use(paths, 0.004, path_s, grid_s, raw_speed, [200.0, 10.0])
    want = _whole(paths, 0.004, path_s, grid_s, raw_speed, [200.0, 10.0])
    assert got.shape == (m,) and got[0] == 0.0
    assert np.array_equal(got, want)
