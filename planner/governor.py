"""The online speed governor: the override an :class:`~planner.online.OnlineStepper` runs with.

A speed override o in [0, 1] scales both programmed speeds (never the distance corrector, which
must keep the object's length; the paper's future work: generate online, within the limits). It
starts at 0 (the robots are at rest) and changes by at most ``OVERRIDE_RATE * sample_time`` per
cycle, so the override itself never makes the acceleration jump. Each cycle the governor takes
the largest of {o + step, o, o - step} whose one-cycle look-ahead (a copy of the generator
stepped with it, IK, the next row's finite differences) keeps every joint velocity and
acceleration within ``GOVERNOR_MARGIN`` of its limit, and never more than the braking cap: near
a goal the override is held to what can still ramp down to 0 before the TCP gets there (the
programmed motion of the paper's generator otherwise stops dead on the goal, a step in
velocity). What it cannot see coming beyond one cycle and the braking distance, it cannot
avoid; the offline repair can.

The functions take the stepper (its generator, checker state and IK) and change nothing of it.
"""

from __future__ import annotations

import math

from coordmotion.limits.tolerances import GOAL_REACHED_MM

#: Largest change of the speed override per second when the governor acts (1/s): 0 to full
#: speed in 0.5 s, a programmed-speed ramp of 2 x speed per s (50 mm/s^2 at 25 mm/s).
OVERRIDE_RATE = 2.0
#: The governor keeps this share of each limit in reserve for the corrector's own motion.
GOVERNOR_MARGIN = 0.9


def choose_override(stepper) -> float:
    """This cycle's override: the largest bounded change the look-ahead allows."""
    o, step = stepper.override, stepper._override_step
    low, high = max(0.0, o - step), min(1.0, o + step, braking_cap(stepper))
    high = max(high, low)  # the change stays bounded even where the cap asks for more
    for candidate in (high, min(max(o, low), high), low):
        if look_ahead_ok(stepper, candidate):
            return candidate
    return low


def braking_cap(stepper) -> float:
    """Largest override from which both TCPs can still ramp down to 0 before their goals.

    Ramping down from o at ``step`` per cycle covers speed * dt * o^2 / (2 step) of path, so
    o <= sqrt(2 step e / (speed dt)) for the remaining distance e of each robot not yet there
    (within GOAL_REACHED_MM it has arrived: the corrector alone may keep it a hair off).
    """
    g, step, dt = stepper.gen, stepper._override_step, stepper.cell.sample_time
    cap = 1.0
    for pos, motion in ((g.a, g.ra), (g.b, g.rb)):
        e = math.dist(pos, motion.goal)
        if e >= GOAL_REACHED_MM and motion.speed > 0.0:
            cap = min(cap, math.sqrt(2.0 * step * e / (motion.speed * dt)))
    return cap


def look_ahead_ok(stepper, override: float) -> bool:
    """Would the next row, stepped with ``override``, keep v and a within the margin?"""
    probe = stepper.gen.copy()
    probe.step(override)
    saved_gen, saved_jt1 = stepper.gen, dict(stepper._jt1)
    stepper.gen = probe
    _, _, joints = stepper._solve_quiet()
    stepper.gen, stepper._jt1 = saved_gen, saved_jt1
    dt = stepper.cell.sample_time
    last, v_old = stepper.checker.last, stepper.checker.v
    vmax, amax = stepper.limits.velocity, stepper.limits.acceleration
    for c, q in enumerate(joints):
        v = (q - last[c]) / dt
        if abs(v) > GOVERNOR_MARGIN * vmax[c] or abs(v - v_old[c]) / dt > GOVERNOR_MARGIN * amax[c]:
            return False
    return True
