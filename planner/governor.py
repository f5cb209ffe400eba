"""The online speed governor: the overrides an :class:`~planner.online.OnlineStepper` runs with.

A speed override in [0, 1] scales a robot's programmed speed (never the distance corrector,
which must keep the object's length; the paper's future work: generate online, within the
limits). The governor keeps two kinds, each starting at 0 (the robots are at rest) and rising
by at most ``OVERRIDE_RATE * sample_time`` per cycle, so no override makes the acceleration jump:

- the *pace*, shared: the share of both programmed speeds the joint limits allow. Each cycle it
  takes the largest of {pace + step, pace, pace - step} whose one-cycle look-ahead (the
  stepper's :meth:`~planner.online.OnlineStepper.look_ahead`: the generator stepped with it, IK,
  the next row's finite differences) keeps every joint velocity and acceleration within
  ``GOVERNOR_MARGIN`` of its limit;
- each robot's own override, the pace held to the robot's *braking cap*: near its goal a robot
  runs no faster than it can still ramp down to 0 before its TCP gets there (the programmed
  motion of the paper's generator otherwise stops dead on the goal, a step in velocity).

The braking cap is per robot because the arrival of one robot must not throttle the other. A
shared override held to the nearer robot's cap crawled: on the paper's layout at 300 / 500 mm/s
robot A, pushed 0.01-0.05 mm off its goal by the corrector while B still moved, held the shared
override at 0.01-0.08 and B crawled its last 450 mm. The cap has no "arrived" exemption either:
it falls continuously to 0 at the goal (a robot a hair off returns at the braking law's
sqrt(2 a e)); the exemption below GOAL_REACHED_MM let the override jump at the threshold.

Where both robots are at their goals in all but the corrector's push, the pair *settles*
(:meth:`Governor.update_settling`): both programmed speeds held at 0 while the corrector alone
moves, until its push would let them end. Fighting the push (the braking law holding each robot
where sqrt(2 a e) meets it) held the distance error the corrector integrates near 0, so its
windup unwound like 1 / t: seconds of tail over hundredths of a millimetre.

Measured (``python benchmarks/online_governor_bench.py --seed S --n 20``), governed online /
offline program: the paper's layout at 300 / 500 mm/s, 1 ms, 6.65 s / 3.79 s = 1.75 with the
shared cap, 4.70 s = 1.24 now; at 500 / 300 mm/s 83.0 s / 6.50 s = 12.8, now 7.69 s = 1.18.
Random plain cells (seeds 1, 7, 20261218): p50 1.11-1.36, p90 1.38-1.82, max 1.95 (seed 1
before: p50 1.53, max 3.35); their brisk copies p50 2.2-2.7, max 3.3-7.9 (before: 5.4, one
never ended).

Tried and dropped: a faster OVERRIDE_RATE (8 / s: plain cells better, brisk random cells worse,
one broke an acceleration limit); a rise 4 x faster than the fall (brisk paper layout 1.19,
random plain cells all under 1.3 on seed 1, but the distance change grew past the 5 mm
tolerance on the paper's layout at 600 / 1000 mm/s and on two random brisk cells, which it kept
before); a TCP ramp of at least 1000 mm/s^2 for slow cells (the pace rate 1000 / the faster
programmed speed where that is over 2 / s: random plain p50 1.36 -> 1.22 on seed 1, but the
distance change doubled, past the tolerance on the paper's own cell, 1.06 x); the generator's
landing offset p dt in the hold-still distance (exact where the last step lands: the paper's
layout at 4 ms 1.32 -> 1.28 and one random brisk cell 7.9 -> 4.9, but 12 other cells of seed 1
slower by 0.01-0.44, as the pair then settles longer); and a look-ahead
that also holds the distance change on course within the tolerance (slower by up to 3.6 x and
the distance still broken: on those cells the corrector's own lag makes it, not the programmed
speeds). What bounds the rest: the override ramps (0.5 s to full speed and back, whatever the
speed), and the settling, which runs at the corrector's slow mode (time constant about
(k_A + k_B) / (k_A / T_A + k_B / T_B), 0.2-0.7 s) where the offline re-timing crosses the same
tail in a few samples; with unequal gains the corrector alone also carries the pair along the
TCP line while it settles (12 mm on one random cell), which the last approach must take back. An
override can only slow the programmed motion toward the goals, never undo the corrector's windup.

What it cannot see coming beyond one cycle and the braking distance, it cannot avoid; the
offline repair can. It reads the stepper through its public face (``look_ahead``,
``corrector_speeds``, ``integral_pushes``, ``to_goals_mm``, ``speeds``, ``override``,
``overrides``, ``override_step``, its cell, limits and checker's last row and velocity) and
changes nothing of it; the stepper sets what it chooses (``set_override``).
"""

from __future__ import annotations

import math

from coordmotion.limits.tolerances import DISTANCE_SETTLED_MM, GOAL_REACHED_MM

#: Largest change of a speed override per second when the governor acts (1/s): 0 to full
#: speed in 0.5 s, a programmed-speed ramp of 2 x speed per s (50 mm/s^2 at 25 mm/s).
OVERRIDE_RATE = 2.0
#: The governor keeps this share of each limit in reserve for the corrector's own motion.
GOVERNOR_MARGIN = 0.9
#: The pair stops settling once robots held still against the corrector's push would be within
#: this share of the generator's end thresholds (so the last approach ends, not creeps, there).
SETTLED_SHARE = 0.5


class Governor:
    """One stepper's governor: :meth:`choose` each cycle; it remembers whether the pair settles."""

    def __init__(self):
        self.settling = False

    def choose(self, stepper) -> tuple[float, tuple[float, float]]:
        """This cycle's pace and the two robots' overrides: the largest bounded change the look-ahead allows."""
        pace, step = stepper.override, stepper.override_step
        previous, caps = stepper.overrides, self.braking_caps(stepper)
        rejected = None
        for candidate, may_rise in ((min(1.0, pace + step), True), (pace, False)):
            own = robot_overrides(previous, candidate, caps, step, may_rise)
            if own != rejected:  # holding may ask for what rising did: no second look
                if look_ahead_ok(stepper, own):
                    return candidate, own
                rejected = own
        return max(0.0, pace - step), tuple(max(0.0, min(cap, last - step)) for last, cap in zip(previous, caps))

    def braking_caps(self, stepper) -> tuple[float, float]:
        """Each robot's largest override from which its TCP can still ramp down to 0 before its goal.

        Ramping down from o at ``step`` per cycle covers speed * dt * o^2 / (2 step) of path, so
        o <= sqrt(2 step e / (speed dt)) for the remaining distance e: a TCP speed of at most
        sqrt(2 a e) with the braking deceleration a = OVERRIDE_RATE * speed, 0 on the goal.
        While the pair settles (:meth:`update_settling`) the caps fall by ``step`` a cycle to 0.
        """
        step, dt = stepper.override_step, stepper.cell.sample_time
        remaining, speeds = stepper.to_goals_mm(), stepper.speeds
        if self.update_settling(stepper, remaining, speeds):
            return tuple(max(0.0, o - step) for o in stepper.overrides)
        return tuple(min(1.0, math.sqrt(2.0 * step * e / (v * dt))) if v > 0.0 else 1.0
                     for e, v in zip(remaining, speeds))

    def update_settling(self, stepper, remaining: tuple, speeds: tuple) -> bool:
        """Does the pair settle: both robots at their goals in all but the corrector's push?

        A robot braking to its goal at deceleration a holds still where its approach speed
        sqrt(2 a e) meets the corrector's push v_c: e = v_c^2 / (2 a) off its goal, and the two
        offsets, along the TCP line, are the distance change. The generator ends only where each
        offset is under GOAL_REACHED_MM and their sum under DISTANCE_SETTLED_MM. Fighting a
        stronger push only slows the corrector's settling: its push falls with the distance
        error it integrates, which the fight holds near 0 (the tail then shrinks like 1 / t, not
        exponentially). So the pair settles, both programmed speeds held at 0 and the corrector
        alone moving, from the cycle both robots are within their braking distance and twice
        their hold-still distance (v_c^2 >= a e), or within the reached threshold, while the
        pushes would hold them too far off, until both the push and the push the integral alone
        keeps (k |I| / T of the paper's PI corrector: its push once the distance is back) would
        hold them within ``SETTLED_SHARE`` of those thresholds.
        """
        if not self.settling:
            # within its braking distance speed / (2 OVERRIDE_RATE) or reached (the corrector's
            # push, a probe step, is only asked for then)
            if not all(e < GOAL_REACHED_MM or 2.0 * OVERRIDE_RATE * e <= v for e, v in zip(remaining, speeds)):
                return False
            pushes = stepper.corrector_speeds()
            near = all(e < GOAL_REACHED_MM or p * p >= OVERRIDE_RATE * speed * e
                       for e, speed, p in zip(remaining, speeds, pushes))
            self.settling = near and not _would_end(pushes, speeds)
        else:
            kept = stepper.integral_pushes()
            self.settling = not (_would_end(stepper.corrector_speeds(), speeds) and _would_end(kept, speeds))
        return self.settling


def _would_end(pushes, speeds) -> bool:
    """Would robots held still against these pushes (mm/s) be within ``SETTLED_SHARE`` of the end?"""
    offsets = [p * p / (2.0 * OVERRIDE_RATE * speed) if speed > 0.0 else 0.0 for p, speed in zip(pushes, speeds)]
    return max(offsets) <= SETTLED_SHARE * GOAL_REACHED_MM and sum(offsets) <= SETTLED_SHARE * DISTANCE_SETTLED_MM


def robot_overrides(previous: tuple, pace: float, caps: tuple, step: float, may_rise: bool) -> tuple:
    """Each robot's override: the pace held to its braking cap, up by at most ``step`` from its
    last one (not at all unless ``may_rise``). It falls as fast as the cap does: the cap is a
    continuous function of the TCP's position, and a TCP the corrector helps toward its goal
    takes it down faster than ``step`` a cycle (held to ``step``, the override lagged behind the
    cap and the last step snapped onto the goal: 4.4 x the acceleration limit on a random cell)."""
    return tuple(min(pace, cap, last + step if may_rise else last) for last, cap in zip(previous, caps))


def look_ahead_ok(stepper, overrides: tuple[float, float]) -> bool:
    """Would the next row, stepped with ``overrides``, keep v and a within the margin?"""
    joints = stepper.look_ahead(overrides)
    dt = stepper.cell.sample_time
    last, v_old = stepper.checker.last, stepper.checker.v
    vmax, amax = stepper.limits.velocity, stepper.limits.acceleration
    for c, q in enumerate(joints):
        v = (q - last[c]) / dt
        if abs(v) > GOVERNOR_MARGIN * vmax[c] or abs(v - v_old[c]) / dt > GOVERNOR_MARGIN * amax[c]:
            return False
    return True
