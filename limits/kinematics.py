"""ZD130S forward and inverse kinematics, in the joint convention of the cell-format spec.

Units at this module's edges: TCP poses ``(x, y, z, gamma)`` in mm and deg in the robot base
frame; joints ``(JT1, JT2, JT3, JT4)`` in deg. Radians only inside.

Forward kinematics (spec, "Robot model zd130s")::

    r = l3 + l1 sin(JT2) + l2 cos(JT3) + l5
    x = r cos(JT1),  y = r sin(JT1)
    z = l4 + l1 cos(JT2) + l2 sin(JT3) - l6
    gamma = JT1 + JT4

The inverse is the paper's closed form, eqs. (5)-(10), written in that convention (elbow up):
JT1 from the TCP's azimuth; the wrist point (the TCP less the horizontal offsets l3 + l5 and the
vertical ones l4, l6) in the arm plane; the shoulder-wrist distance d; the lower arm's angle from
the law of cosines in the triangle (l1, l2, d); the upper arm's absolute angle from the rest of
the wrist vector; JT4 from gamma. The paper's figure is not available, so the convention is the
spec's, not necessarily the paper's sign choices.

Every function has a vectorised form over arrays of shape (..., 4) and the online loop has
a scalar one (:func:`ik_scalar`, plain floats, no numpy); the tests check one against the other.
Nothing returns NaN: an unreachable pose gets the nearest reachable arm configuration and a
status, a singular one (TCP on the JT1 axis) keeps the previous JT1.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np

from coordmotion.limits.models import Links
from coordmotion.limits.tolerances import SINGULAR_RADIUS_MM


class IKStatus(IntEnum):
    """Outcome of the inverse kinematics for one pose."""

    OK = 0
    TOO_FAR = 1  # wrist farther than l1 + l2 from the shoulder
    TOO_NEAR = 2  # wrist nearer than |l1 - l2| to the shoulder
    SINGULAR = 3  # TCP on the JT1 axis: JT1 undefined


def fk(links: Links, joints_deg: np.ndarray) -> np.ndarray:
    """TCP pose in the base frame, shape (..., 4) [mm, mm, mm, deg], of joints (..., 4) [deg]."""
    q = np.radians(np.asarray(joints_deg, dtype=np.float64))
    q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
    r = links.l3 + links.l1 * np.sin(q2) + links.l2 * np.cos(q3) + links.l5
    out = np.empty(q.shape, dtype=np.float64)
    out[..., 0] = r * np.cos(q1)
    out[..., 1] = r * np.sin(q1)
    out[..., 2] = links.l4 + links.l1 * np.cos(q2) + links.l2 * np.sin(q3) - links.l6
    out[..., 3] = np.degrees(q1 + q[..., 3])
    return out


def ik(
    links: Links, poses: np.ndarray, jt1_seed_deg: float = 0.0, *, continuous: bool = True,
    out: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Joints (..., 4) [deg] and :class:`IKStatus` codes (...) for TCP poses (..., 4) [mm, deg].

    Along the first axis the poses are read as a trajectory: JT1 is unwrapped (continuous, no
    360 deg jumps between rows) starting from the branch nearest ``jt1_seed_deg``, and
    JT4 = gamma - JT1 follows it (eq. (10) with JT1 of eq. (5)); gamma itself is taken as given,
    so a continuous gamma gives a continuous JT4. A singular row keeps the JT1 of the row
    before it (or the seed).

    ``continuous=False`` reads the rows as independent poses (a batch, not a trajectory): each
    row's JT1 is the branch nearest ``jt1_seed_deg`` on its own and a singular row takes the
    seed. It skips the unwrap along axis 0; for a trajectory without a jump across +-180 deg
    (and without singular rows) both give the same joints.

    The numbers are those of :func:`ik_scalar` to float64 round-off (a few ulp, not bit for
    bit): sin and cos of the lower arm angle come from the angle-sum identities with the
    triangle's own cosines instead of two more transcendental passes, and radii from sqrt
    rather than hypot (no overflow at robot sizes).

    ``out``: (joints, status) arrays of the result's shapes (float64, int8; views of wider
    arrays are fine) written in place and returned, so a caller assembling both robots' columns
    needs no second copy.
    """
    p = np.asarray(poses, dtype=np.float64)
    if p.ndim == 1 and out is None:  # one pose: a trajectory of one row
        joints, status = ik(links, p[np.newaxis], jt1_seed_deg, continuous=continuous)
        return joints[0], status.reshape(())
    if out is None:
        joints = np.empty(p.shape, dtype=np.float64)
        status = np.zeros(p.shape[:-1], dtype=np.int8)
    else:
        joints, status = out
        if joints.shape != p.shape or status.shape != p.shape[:-1] or p.ndim < 2:
            raise ValueError(f"out shapes {joints.shape}, {status.shape} do not fit poses {p.shape}")
        status[...] = 0
    q1 = np.empty(p.shape[:-1], dtype=np.float64)  # eq. (5), rad, before the branch is chosen
    # In blocks of rows: the dozen temporaries of a block stay in the CPU cache, where over the
    # whole array each pass would go to memory (about 2x faster at 1e6 poses).
    rows = max(1, _IK_BLOCK // max(1, q1[:1].size))
    for first in range(0, p.shape[0], rows):
        block = slice(first, first + rows)
        _arm(links, p[block], q1[block], joints[block], status[block])
    singular = status == IKStatus.SINGULAR
    seed = math.radians(jt1_seed_deg)
    if continuous:
        q1 = _unwrap_from(_fill_singular(q1, singular, seed), seed)
    else:
        if singular.any():
            q1[singular] = seed
        if seed != 0.0:  # from 0 every atan2 value already is the nearest branch
            q1 += _TWO_PI * np.rint((seed - q1) * (1.0 / _TWO_PI))
    np.multiply(q1, _DEG, out=joints[..., 0])
    np.subtract(p[..., 3], joints[..., 0], out=joints[..., 3])  # JT4 = gamma - JT1
    return joints, status


#: Poses per block of :func:`ik` (a dozen float64 temporaries of this size fit in L2).
_IK_BLOCK = 8192


def _arm(links: Links, p: np.ndarray, q1: np.ndarray, joints: np.ndarray, status: np.ndarray) -> None:
    """Eqs. (5)-(10) for a block of poses (..., 4): raw atan2 JT1 (rad) into ``q1``, JT2 and JT3
    (deg) into ``joints[..., 1:3]``, and the status codes (``status`` comes in zeroed)."""
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    np.arctan2(y, x, out=q1)  # eq. (5)
    radius = np.sqrt(x * x + y * y)
    singular = radius < SINGULAR_RADIUS_MM
    wrist_r = radius
    wrist_r -= links.l3 + links.l5  # eq. (6)
    wrist_z = z - (links.l4 - links.l6)  # eq. (7)
    d = np.sqrt(wrist_r * wrist_r + wrist_z * wrist_z)  # eq. (8)
    d_min, d_max = abs(links.l1 - links.l2), links.l1 + links.l2
    too_far, too_near = d > d_max, d < d_min
    clipped = too_far.any() or too_near.any()
    if clipped:
        status[too_far] = IKStatus.TOO_FAR
        status[too_near] = IKStatus.TOO_NEAR
    if singular.any():
        status[singular] = IKStatus.SINGULAR
    if clipped or d_min <= 0.0:
        d_c = np.clip(d, max(d_min, 1e-9), d_max)
        scale = d_c / np.where(d > 0.0, d, 1.0)
        reach_r, reach_z = wrist_r * scale, wrist_z * scale  # the wrist moved onto the reach
        d_safe = np.where(d > 0.0, d, 1.0)
        cos_phi, sin_phi = np.where(d > 0.0, wrist_r / d_safe, 1.0), wrist_z / d_safe
    else:  # every pose reachable: d_c = d, scale 1
        d_c, reach_r, reach_z = d, wrist_r, wrist_z
        cos_phi, sin_phi = wrist_r / d, wrist_z / d
    # law of cosines in the triangle (l1, l2, d): beta at the shoulder between d and l1
    cos_beta = d_c * d_c
    cos_beta += links.l1**2 - links.l2**2
    cos_beta /= 2.0 * links.l1 * d_c
    np.clip(cos_beta, -1.0, 1.0, out=cos_beta)
    sin_beta = np.sqrt((1.0 - cos_beta) * (1.0 + cos_beta))
    lower = np.arctan2(wrist_z, wrist_r)
    lower += np.arccos(cos_beta)  # eq. (9), lower arm from the horizontal
    # sin/cos of phi + beta (phi = the wrist's elevation) by the angle-sum identities
    sin_lower = sin_phi * cos_beta
    sin_lower += cos_phi * sin_beta
    cos_lower = cos_phi * cos_beta
    cos_lower -= sin_phi * sin_beta
    sin_lower *= -links.l1
    sin_lower += reach_z
    cos_lower *= -links.l1
    cos_lower += reach_r
    np.subtract(90.0, np.multiply(lower, _DEG, out=lower), out=joints[..., 1])
    np.multiply(np.arctan2(sin_lower, cos_lower, out=sin_lower), _DEG, out=joints[..., 2])  # eq. (10)


def _unwrap_from(q1: np.ndarray, seed: float) -> np.ndarray:
    """``q1`` (rad) made continuous along axis 0, its first row on the branch nearest ``seed``.

    What ``np.unwrap`` does with the default discontinuity pi, in whole turns: a step of
    more than half a turn between rows is taken the short way round.
    """
    turns = np.empty(q1.shape)
    turns[:1] = np.rint((seed - q1[:1]) * (1.0 / _TWO_PI))
    np.subtract(q1[:-1], q1[1:], out=turns[1:])
    turns[1:] *= 1.0 / _TWO_PI
    np.rint(turns[1:], out=turns[1:])
    np.cumsum(turns, axis=0, out=turns)
    turns *= _TWO_PI
    turns += q1
    return turns


def _fill_singular(q1: np.ndarray, singular: np.ndarray, seed: float) -> np.ndarray:
    """JT1 with each singular row replaced by the last regular row before it (or the seed)."""
    if not singular.any():
        return q1
    q1 = q1.copy()
    index = np.where(~singular, np.arange(q1.shape[0]).reshape((-1,) + (1,) * (q1.ndim - 1)), -1)
    last = np.maximum.accumulate(index, axis=0)
    filled = np.take_along_axis(q1, np.maximum(last, 0), axis=0)
    return np.where(last >= 0, filled, seed)


def fk_scalar(links: Links, q1: float, q2: float, q3: float, q4: float) -> tuple[float, float, float, float]:
    """Scalar :func:`fk` for the online loop: joints in deg -> (x, y, z, gamma) in mm, deg."""
    a1, a2, a3 = math.radians(q1), math.radians(q2), math.radians(q3)
    r = links.l3 + links.l1 * math.sin(a2) + links.l2 * math.cos(a3) + links.l5
    z = links.l4 + links.l1 * math.cos(a2) + links.l2 * math.sin(a3) - links.l6
    return r * math.cos(a1), r * math.sin(a1), z, q1 + q4


def ik_scalar(
    links: Links, x: float, y: float, z: float, gamma_deg: float, jt1_prev_deg: float
) -> tuple[float, float, float, float, int]:
    """Scalar :func:`ik` for one pose: (JT1, JT2, JT3, JT4) in deg and an :class:`IKStatus`.

    JT1 is taken on the branch nearest ``jt1_prev_deg`` (the previous step's JT1), so a
    trajectory stepped through this function stays continuous. The online loop calls
    :func:`ik_scalar_of` once and then its result, which skips the per-call lookup.
    """
    return ik_scalar_of(links)(x, y, z, gamma_deg, jt1_prev_deg)


_BOUND: dict[int, tuple[Links, object]] = {}


def ik_scalar_of(links: Links):
    """:func:`ik_scalar` bound to ``links``: ``f(x, y, z, gamma_deg, jt1_prev_deg)``, same results.

    The link constants are folded once, so one call is a few hundred nanoseconds of plain float
    arithmetic (the online loop's budget is a few microseconds for the whole cycle). Every
    expression keeps the evaluation order of the formulas below, so the results are bit for bit
    those of the straightforward form; only invariant sub-expressions are hoisted.
    """
    entry = _BOUND.get(id(links))
    if entry is not None and entry[0] is links:
        return entry[1]
    solve = _bind(links)
    _BOUND[id(links)] = (links, solve)
    return solve


_OK, _TOO_FAR, _TOO_NEAR, _SINGULAR = (int(s) for s in IKStatus)
_DEG = 180.0 / math.pi  # math.degrees(x) is exactly x * (180 / pi), math.radians x * (pi / 180)
_RAD = math.pi / 180.0
_TWO_PI = 2.0 * math.pi


def _bind(links: Links):
    l1, l3, l4, l5, l6 = links.l1, links.l3, links.l4, links.l5, links.l6
    l1_sq, l2_sq, two_l1 = l1 * l1, links.l2 * links.l2, 2.0 * l1
    d_min, d_max = abs(l1 - links.l2), l1 + links.l2
    d_floor = max(d_min, 1e-9)
    hypot, atan2, acos, sin, cos = math.hypot, math.atan2, math.acos, math.sin, math.cos

    def solve(x: float, y: float, z: float, gamma_deg: float, jt1_prev_deg: float):
        radius = hypot(x, y)
        if radius < SINGULAR_RADIUS_MM:
            status = _SINGULAR
            a1 = jt1_prev_deg * _RAD
        else:
            status = _OK
            a1 = atan2(y, x)  # eq. (5), on the branch nearest the previous JT1
            a1 = a1 + _TWO_PI * round((jt1_prev_deg * _RAD - a1) / _TWO_PI)
        wrist_r = radius - l3 - l5  # eq. (6)
        wrist_z = z - l4 + l6  # eq. (7)
        d = hypot(wrist_r, wrist_z)  # eq. (8)
        if d > d_max:
            status = status or _TOO_FAR
            d_c = d_max
        elif d < d_min:
            status = status or _TOO_NEAR
            d_c = d_floor
        else:  # reachable: d_c / d is exactly 1, so the wrist vector is used as it is
            cos_beta = (l1_sq + d * d - l2_sq) / (two_l1 * d)
            cos_beta = cos_beta if cos_beta > -1.0 else -1.0
            cos_beta = cos_beta if cos_beta < 1.0 else 1.0
            lower = atan2(wrist_z, wrist_r) + acos(cos_beta)  # eq. (9)
            a3 = atan2(wrist_z - l1 * sin(lower), wrist_r - l1 * cos(lower))  # eq. (10)
            q1 = a1 * _DEG
            return q1, 90.0 - lower * _DEG, a3 * _DEG, gamma_deg - q1, status
        cos_beta = (l1_sq + d_c * d_c - l2_sq) / (two_l1 * d_c)
        cos_beta = cos_beta if cos_beta > -1.0 else -1.0
        cos_beta = cos_beta if cos_beta < 1.0 else 1.0
        lower = atan2(wrist_z, wrist_r) + acos(cos_beta)  # eq. (9)
        scale = d_c / d if d > 0.0 else 1.0
        a3 = atan2(  # eq. (10)
            wrist_z * scale - l1 * sin(lower), wrist_r * scale - l1 * cos(lower)
        )
        q1 = a1 * _DEG
        return q1, 90.0 - lower * _DEG, a3 * _DEG, gamma_deg - q1, status

    return solve
