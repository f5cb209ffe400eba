"""The scalar distances (one pair, plain floats) against the vectorised ones, on seeded random pairs.

The vectorised forms are checked against brute-force sampling in test_distances.py; here each
scalar form must give the same number to 1e-9 mm on many random cases, including the awkward
ones: nearly parallel and degenerate (point) segments, segments with a coordinate that does not
move, segments inside a box, boxes that overlap.
"""

import numpy as np
import pytest

from coordmotion.limits.distances import (box_box, box_box_scalar, level_box_box, level_box_box_scalar, segment_box,
                              segment_box_scalar, segment_segment, segment_segment_scalar, vertical_segment_box,
                              vertical_segment_box_scalar)

CASES = 2000
TOL_MM = 1e-9


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(1616)


def _tuples(a: np.ndarray) -> list[tuple]:
    return [tuple(r) for r in a.tolist()]


def _boxes(rng, n):
    lo = rng.normal(0.0, 400.0, (n, 3))
    return lo, lo + rng.uniform(1.0, 800.0, (n, 3))


def test_segment_segment_scalar_equals_the_vectorised(rng):
    p0, p1, q0, q1 = (rng.normal(0.0, 400.0, (CASES, 3)) for _ in range(4))
    q1[:400] = q0[:400] + (p1[:400] - p0[:400]) * rng.uniform(-2.0, 2.0, (400, 1))  # parallel
    q1[:200, 0] += rng.normal(0.0, 1e-4, 200)  # nearly so
    p1[400:500] = p0[400:500]  # p a point
    q1[450:550] = q0[450:550]  # q a point (both for 450..499)
    want = segment_segment(p0, p1, q0, q1)
    got = [segment_segment_scalar(*c) for c in zip(*(_tuples(v) for v in (p0, p1, q0, q1)))]
    np.testing.assert_allclose(got, want, rtol=0.0, atol=TOL_MM)


def test_segment_box_scalar_equals_the_vectorised(rng):
    p0, p1 = rng.normal(0.0, 600.0, (CASES, 3)), rng.normal(0.0, 600.0, (CASES, 3))
    lo, hi = _boxes(rng, CASES)
    p1[:300, 2] = p0[:300, 2]  # a coordinate that does not move
    p1[300:400, :2] = p0[300:400, :2]  # vertical
    p1[400:450] = p0[400:450]  # a point
    inside = slice(450, 600)
    p0[inside] = lo[inside] + rng.uniform(0.0, 1.0, (150, 3)) * (hi[inside] - lo[inside])  # starts inside
    want = segment_box(p0, p1, lo, hi)
    got = [segment_box_scalar(*c) for c in zip(*(_tuples(v) for v in (p0, p1, lo, hi)))]
    np.testing.assert_allclose(got, want, rtol=0.0, atol=TOL_MM)
    assert (want[inside] == 0.0).all() and (want > 0.0).sum() > CASES // 2  # both kinds were exercised


def test_vertical_segment_box_scalar_equals_the_vectorised(rng):
    x, y, z0, z1 = (rng.normal(0.0, 600.0, CASES) for _ in range(4))
    lo, hi = _boxes(rng, CASES)
    want = vertical_segment_box(x, y, z0, z1, lo, hi)
    got = [vertical_segment_box_scalar(*c[:4], tuple(c[4]), tuple(c[5]))
           for c in zip(x.tolist(), y.tolist(), z0.tolist(), z1.tolist(), lo.tolist(), hi.tolist())]
    np.testing.assert_allclose(got, want, rtol=0.0, atol=TOL_MM)


def _frames(rng, n, level):
    u = rng.normal(size=(n, 3))
    if level:
        u[:, 2] = 0.0
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross([0.0, 0.0, 1.0], u)
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    return np.stack([u, w, np.cross(u, w)], axis=1)


def test_box_box_scalar_equals_the_vectorised(rng):
    n = 500  # 24 segment-box distances each
    center = rng.normal(0.0, 500.0, (n, 3))
    axes = _frames(rng, n, level=False)
    half = rng.uniform(20.0, 600.0, (n, 3))
    lo, hi = _boxes(rng, n)
    want = box_box(center, axes, half, lo, hi)
    got = [box_box_scalar(tuple(c), tuple(map(tuple, a)), tuple(h), tuple(lo_), tuple(hi_))
           for c, a, h, lo_, hi_ in zip(center.tolist(), axes.tolist(), half.tolist(), lo.tolist(), hi.tolist())]
    np.testing.assert_allclose(got, want, rtol=0.0, atol=TOL_MM)
    assert (want == 0.0).any() and (want > 0.0).any()


def test_level_box_box_scalar_equals_the_vectorised(rng):
    center = rng.normal(0.0, 500.0, (CASES, 3))
    along = _frames(rng, CASES, level=True)[:, 0, :2]
    half = rng.uniform(20.0, 600.0, (CASES, 3))
    lo, hi = _boxes(rng, CASES)
    want = level_box_box(center, along, half, lo, hi)
    got = [level_box_box_scalar(tuple(c), tuple(a), tuple(h), tuple(lo_), tuple(hi_))
           for c, a, h, lo_, hi_ in zip(center.tolist(), along.tolist(), half.tolist(), lo.tolist(), hi.tolist())]
    np.testing.assert_allclose(got, want, rtol=0.0, atol=TOL_MM)
    assert (want == 0.0).any() and (want > 0.0).any()
