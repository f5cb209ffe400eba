"""Closed-form distances against brute-force sampling of the surfaces, and by hand.

The brute force samples one body densely and measures each sample's distance to the other body
with a routine written here (a projection or a clip); its least value is never below the true
distance and above it by at most half the sampling step (distance is 1-Lipschitz), so both
directions are asserted.
"""

import math

import numpy as np
import pytest

from coordmotion.limits.distances import (box_box, box_gap, level_box_box, point_box, segment_box, segment_segment,
                              vertical_segment_box)

CASES = 300


def _to_box(points, lo, hi):
    return np.linalg.norm(points - np.clip(points, lo, hi), axis=-1)


def _to_segment(points, a, b):
    d = b - a
    t = np.clip(np.sum((points - a) * d, axis=-1) / np.sum(d * d, axis=-1), 0.0, 1.0)
    return np.linalg.norm(points - a - t[..., None] * d, axis=-1)


def _along(p0, p1, count):
    t = np.linspace(0.0, 1.0, count)
    return p0[:, None] + t[None, :, None] * (p1 - p0)[:, None]


def _assert_brute(exact, brute, step):
    assert np.all(exact <= brute + 1e-9)
    assert np.all(brute <= exact + step / 2.0 + 1e-9)


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(20261213)


def test_segment_segment_brute_force(rng):
    p0, p1, q0, q1 = (rng.normal(0.0, 300.0, (CASES, 3)) for _ in range(4))
    # a third of the cases nearly parallel, a few exactly so
    q1[:100] = q0[:100] + (p1[:100] - p0[:100]) * rng.uniform(0.2, 2.0, (100, 1))
    q1[:100, :1] += rng.normal(0.0, 1e-3, (100, 1)) * (np.arange(100)[:, None] % 2)
    count = 4001
    brute = _to_segment(_along(p0, p1, count), q0[:, None], q1[:, None]).min(axis=1)
    step = np.linalg.norm(p1 - p0, axis=1) / (count - 1)
    _assert_brute(segment_segment(p0, p1, q0, q1), brute, step)


def test_segment_segment_by_hand():
    o = np.zeros(3)
    # crossing at right angles 50 apart in z
    assert segment_segment(o - [100, 0, 0], o + [100, 0, 0], [0, -100, 50], [0, 100, 50]) == pytest.approx(50.0)
    # parallel, overlapping: the gap between the lines; parallel, end to end: endpoint to endpoint
    assert segment_segment(o, [100, 0, 0], [20, 30, 40], [80, 30, 40]) == pytest.approx(50.0)
    assert segment_segment(o, [100, 0, 0], [130, 40, 0], [200, 40, 0]) == pytest.approx(50.0)
    # one segment a point
    assert segment_segment(o, o, [3, -10, 4], [3, 10, 4]) == pytest.approx(5.0)


def test_segment_box_brute_force(rng):
    p0, p1 = rng.normal(0.0, 300.0, (CASES, 3)), rng.normal(0.0, 300.0, (CASES, 3))
    p1[:60, 1:] = p0[:60, 1:]  # axis-parallel segments: coordinates without kinks
    p1[60:90] = p0[60:90]  # points
    lo = rng.normal(0.0, 150.0, (CASES, 3))
    hi = lo + rng.uniform(5.0, 300.0, (CASES, 3))
    through = slice(90, 120)  # through their box's centre
    p1[through] = (lo[through] + hi[through]) - p0[through]
    count = 4001
    brute = _to_box(_along(p0, p1, count), lo[:, None], hi[:, None]).min(axis=1)
    step = np.linalg.norm(p1 - p0, axis=1) / (count - 1)
    exact = segment_box(p0, p1, lo, hi)
    _assert_brute(exact, brute, step)
    assert np.all(exact[through] == 0.0) and (exact > 0.0).sum() > 200


def test_segment_box_by_hand():
    lo, hi = np.array([0.0, 0.0, 0.0]), np.array([100.0, 100.0, 100.0])
    assert segment_box([-50, 50, 50], [150, 50, 50], lo, hi) == 0.0  # through it
    assert segment_box([-50, 50, 130], [150, 50, 130], lo, hi) == pytest.approx(30.0)  # above a face
    # past an edge, diagonally: closest to the edge x = 100, z = 100 at 45 deg
    assert segment_box([130, -50, 130], [130, 150, 130], lo, hi) == pytest.approx(30.0 * math.sqrt(2.0))
    # a segment whose middle comes nearest a corner: from (200, 0, 200) to (0, 200, 200),
    # nearest (100, 100, 200)-ish; the corner (100, 100, 100) is 100 below the midpoint
    assert segment_box([200, 0, 200], [0, 200, 200], lo, hi) == pytest.approx(100.0)
    assert point_box([103, 104, 50], lo, hi) == pytest.approx(5.0)
    assert box_gap([0, 0, 0], [1, 1, 1], [4, 5, 1], [6, 6, 2]) == pytest.approx(5.0)


def _rotations(rng, count):
    q = rng.normal(size=(count, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    # rows: the rotated box's axes
    return np.stack([
        np.column_stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)]),
        np.column_stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)]),
        np.column_stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)]),
    ], axis=1)


def _face_grid(count):
    """Points on the surface of the cube [-1, 1]^3, a count x count grid on each face."""
    u = np.linspace(-1.0, 1.0, count)
    a, b = (g.ravel() for g in np.meshgrid(u, u))
    faces = []
    for axis in range(3):
        for side in (-1.0, 1.0):
            f = np.empty((a.size, 3))
            f[:, axis] = side
            f[:, (axis + 1) % 3], f[:, (axis + 2) % 3] = a, b
            faces.append(f)
    return np.concatenate(faces)


def test_box_box_brute_force(rng):
    axes = _rotations(rng, CASES)
    centre = rng.normal(0.0, 200.0, (CASES, 3))
    half = rng.uniform(5.0, 120.0, (CASES, 3))
    lo = rng.normal(0.0, 150.0, (CASES, 3))
    hi = lo + rng.uniform(10.0, 240.0, (CASES, 3))
    count = 31
    grid = _face_grid(count)
    # the oriented box's surface against the axis-aligned box, and the other way in the oriented frame
    own = centre[:, None] + np.einsum("mk,nkj->nmj", grid * 1.0, axes * half[:, :, None])
    brute = _to_box(own, lo[:, None], hi[:, None]).min(axis=1)
    mid, size = (lo + hi) / 2.0, (hi - lo) / 2.0
    other = mid[:, None] + grid[None] * size[:, None]
    local = np.einsum("nmj,nkj->nmk", other - centre[:, None], axes)
    brute = np.minimum(brute, _to_box(local, -half[:, None], half[:, None]).min(axis=1))
    spacing = 2.0 * np.maximum(half.max(axis=1), size.max(axis=1)) / (count - 1)
    exact = box_box(centre, axes, half, lo, hi)
    _assert_brute(exact, brute, math.sqrt(2.0) * spacing)
    assert (exact == 0.0).sum() > 10 and (exact > 0.0).sum() > 100


def test_box_box_by_hand():
    eye = np.eye(3)
    lo, hi = np.array([0.0, 0.0, 0.0]), np.array([100.0, 100.0, 100.0])
    # a cube of half-size 10 beside the box face x = 100, 5 away
    assert box_box([115.0, 50.0, 50.0], eye, [10.0, 10.0, 10.0], lo, hi) == pytest.approx(5.0)
    # turned 45 deg about z, its edge toward the face: the edge sits 10 sqrt(2) from its centre
    c, s = math.cos(math.pi / 4), math.sin(math.pi / 4)
    turned = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    expected = 130.0 - 10.0 * math.sqrt(2.0) - 100.0
    assert box_box([130.0, 50.0, 50.0], turned, [10.0, 10.0, 10.0], lo, hi) == pytest.approx(expected)
    assert level_box_box([130.0, 50.0, 50.0], [c, s], [10.0, 10.0, 10.0], lo, hi) == pytest.approx(expected)
    # a long thin bar crossing over the box's top like a plus sign: no corner of either is inside
    # the other's footprint, the footprints still overlap: the distance is the z gap alone
    bar = ([50.0, 50.0, 120.0], [1.0, 0.0], [300.0, 5.0, 10.0])
    assert level_box_box(*bar, lo, hi) == pytest.approx(10.0)
    assert box_box(bar[0], eye, bar[2], lo, hi) == pytest.approx(10.0)
    # one inside the other
    assert box_box([50.0, 50.0, 50.0], turned, [5.0, 5.0, 5.0], lo, hi) == 0.0


def test_level_box_box_is_box_box_for_level_boxes(rng):
    angle = rng.uniform(0.0, 2.0 * math.pi, CASES)
    along = np.column_stack([np.cos(angle), np.sin(angle)])
    zeros = np.zeros(CASES)
    axes = np.stack([np.column_stack([along, zeros]), np.column_stack([-along[:, 1], along[:, 0], zeros]),
                     np.tile([0.0, 0.0, 1.0], (CASES, 1))], axis=1)
    centre = rng.normal(0.0, 200.0, (CASES, 3))
    half = rng.uniform(5.0, 300.0, (CASES, 3))
    lo = rng.normal(0.0, 150.0, (CASES, 3))
    hi = lo + rng.uniform(10.0, 240.0, (CASES, 3))
    level = level_box_box(centre, along, half, lo, hi)
    np.testing.assert_allclose(level, box_box(centre, axes, half, lo, hi), atol=1e-9)
    assert (level == 0.0).sum() > 10 and (level > 0.0).sum() > 100


def test_vertical_segment_box_brute_force(rng):
    x, y = rng.normal(0.0, 200.0, CASES), rng.normal(0.0, 200.0, CASES)
    z0, z1 = rng.normal(0.0, 200.0, CASES), rng.normal(0.0, 200.0, CASES)
    lo = rng.normal(0.0, 150.0, (CASES, 3))
    hi = lo + rng.uniform(5.0, 300.0, (CASES, 3))
    p0, p1 = np.column_stack([x, y, z0]), np.column_stack([x, y, z1])
    count = 4001
    brute = _to_box(_along(p0, p1, count), lo[:, None], hi[:, None]).min(axis=1)
    exact = vertical_segment_box(x, y, z0, z1, lo, hi)
    _assert_brute(exact, brute, np.abs(z1 - z0) / (count - 1))
    np.testing.assert_allclose(exact, segment_box(p0, p1, lo, hi), atol=1e-9)
    assert (exact == 0.0).any() and (exact > 0.0).sum() > 200
