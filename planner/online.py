"""The online loop: generator step, IK of both robots and the per-step checks, one cycle per call.

:class:`OnlineStepper` is what a real control loop would call every sample time: it advances the
paper's generator (:mod:`planner.generator`), maps both TCPs into their base frames (eqs. 1-4,
:mod:`planner.frames`), solves the ZD130S IK (eqs. 5-10, :mod:`limits.kinematics`) and checks the
new joint row with the online forms of the one checker (:mod:`limits.checks`: joint limits,
TCP-TCP distance, reach and singularity; :mod:`limits.clearance`: the station's clearance, arm-arm,
arm-obstacle and part-obstacle, reported at the cycle a pair first comes too close).

With ``governor=True`` it re-times itself within the joint limits (:mod:`planner.governor`), so
a loop that uses it directly need not wait for an offline pass: the generator then runs at its
programmed speeds a horizon ahead of the output (each of its samples' TCPs moved onto the
object's length, the offline ``rigid-length`` repair), and each cycle writes the joints at the
point of that raw path the governor chose. Without the governor a loop may scale the programmed
speeds itself (:meth:`OnlineStepper.set_override`, a feed-rate knob, with
:meth:`OnlineStepper.look_ahead` to see the next row a pair of overrides would give).
"""

from __future__ import annotations

import math
from array import array
from dataclasses import dataclass

from coordmotion.limits.checks import DistanceFinding, PairLimits, ReachFindings, StepChecker, Violation, sort_violations
from coordmotion.limits.clearance import ClearanceStepper
from coordmotion.limits.kinematics import ik_scalar_of
from coordmotion.planner.cell import Cell
from coordmotion.planner.frames import task2base_scalar_of
from coordmotion.planner.generator import CoordinatedGenerator, motions_in_za, run_batch
from coordmotion.planner.governor import MAX_POINTS, RAW_STEPS_PER_MS, Governor


@dataclass
class Cycle:
    """One control cycle's output: time (s), TCPs (mm, deg), joints (deg), checks."""

    t: float
    tcp_a_in_za: tuple  # x, y, z, gamma
    tcp_b_in_zb: tuple
    joints: tuple  # A.jt1..A.jt4, B.jt1..B.jt4
    distance_change: float  # mm
    ok: bool  # every check held at this cycle
    done: bool
    override: float  # the share of the programmed speeds (governed: min(1, time_scale))
    clearance: tuple = ()  # Violations (kind "clearance") of the pairs first too close at this cycle
    overrides: tuple = (1.0, 1.0)  # A's and B's own override this cycle
    time_scale: float = 1.0  # governed: raw samples the output advanced this cycle (1: the raw timing)


class OnlineStepper:
    """The pair's online loop. ``cycle()`` advances one sample time and returns a :class:`Cycle`."""

    def __init__(self, cell: Cell, governor: bool = False):
        self.cell = cell
        self.gen = CoordinatedGenerator(*motions_in_za(cell), cell.sample_time)
        self.limits = PairLimits.of(cell.robots["A"].limits, cell.robots["B"].limits)
        self.checker = StepChecker(self.limits, cell.sample_time)
        #: A's and B's programmed speeds (mm/s), what an override of 1 runs.
        self.speeds = (self.gen.ra.speed, self.gen.rb.speed)
        self.governor = None
        if governor:
            self.governor = Governor(self.limits.velocity, self.limits.acceleration, self.speeds, cell.sample_time)
        self.override, self.overrides = 1.0, (1.0, 1.0)
        self._k = 0  # governed: the output's cycles (the generator runs ahead)
        self._scratch = array("d")  # governed: the batch's rows, not kept
        self._raw_budget = max(1, round(RAW_STEPS_PER_MS * cell.sample_time * 1000.0))
        self._frames = {n: tuple(float(v) for v in cell.robots[n].task_in_base) for n in "AB"}
        self._links = {n: cell.robots[n].model.links for n in "AB"}
        self._offset = tuple(float(v) for v in cell.b_in_a)
        self._jt1 = {"A": 0.0, "B": 0.0}
        self._task2base = (task2base_scalar_of(self._frames["A"]), task2base_scalar_of(self._frames["B"]))
        self._ik = (ik_scalar_of(self._links["A"]), ik_scalar_of(self._links["B"]))
        self.reach = ReachFindings()
        self.distance = DistanceFinding(cell.distance_tolerance)
        # only the findings are kept: a loop may run for hours
        self.clearance = ClearanceStepper(cell.station, cell.sample_time, keep_distances=False)
        self.first = self._solve()  # joints and poses at t = 0
        self.checker.push(self.first[2])
        self.clearance.push(self.first[2])
        if governor:
            self.governor.append(self.first[2], self.first[:2])
            if self.gen.done:
                self.governor.end()

    def _solve(self) -> tuple[tuple, tuple, tuple]:
        g = self.gen
        a, b = g.a, g.b
        ox, oy, oz = self._offset
        ax, ay, az, gamma_a = a[0], a[1], a[2], g.gamma_a
        bx, by, bz, gamma_b = b[0] - ox, b[1] - oy, b[2] - oz, g.gamma_b
        if self.governor is not None and g.dl != 0.0 and g.dl + g.l0 > 0.0:
            # rigid-length (as offline): both TCPs moved half the change each along their line
            vx, vy, vz = b[0] - ax, b[1] - ay, b[2] - az
            f = 0.5 * g.dl / (g.dl + g.l0)
            ax, ay, az = ax + f * vx, ay + f * vy, az + f * vz
            bx, by, bz = bx - f * vx, by - f * vy, bz - f * vz
        jt1 = self._jt1
        to_base_a, to_base_b = self._task2base
        ik_a, ik_b = self._ik
        xa, ya, za, ga = to_base_a(ax, ay, az, gamma_a)  # task frame -> base frame, eqs. (1)-(4)
        xb, yb, zb, gb = to_base_b(bx, by, bz, gamma_b)
        a1, a2, a3, a4, status_a = ik_a(xa, ya, za, ga, jt1["A"])
        jt1["A"] = a1
        if status_a:
            self._note_reach("A", status_a, (xa, ya, za, ga))
        b1, b2, b3, b4, status_b = ik_b(xb, yb, zb, gb, jt1["B"])
        jt1["B"] = b1
        if status_b:
            self._note_reach("B", status_b, (xb, yb, zb, gb))
        return (ax, ay, az, gamma_a), (bx, by, bz, gamma_b), (a1, a2, a3, a4, b1, b2, b3, b4)

    def _note_reach(self, robot: str, status: int, base: tuple) -> None:
        self.reach.note(robot, self._links[robot], status, base, self.gen.t)

    def set_override(self, override: float, overrides: tuple[float, float] | None = None) -> None:
        """The speed overrides the next cycles run with, each in [0, 1].

        ``override`` scales both programmed speeds; ``overrides`` (A's, B's), when given, are what
        each robot runs with instead. For a loop without the governor: with ``governor=True`` the
        generator runs at its programmed speeds and the governor re-times the output instead.
        """
        oa, ob = (override, override) if overrides is None else overrides
        if not (0.0 <= override <= 1.0 and 0.0 <= oa <= 1.0 and 0.0 <= ob <= 1.0):  # NaN fails too
            raise ValueError(f"speed overrides must lie in [0, 1], got {override!r} and {(oa, ob)!r}")
        self.override, self.overrides = float(override), (float(oa), float(ob))

    def look_ahead(self, overrides: tuple[float, float]) -> tuple:
        """The joints (A.jt1..B.jt4, deg) the next cycle would give with A's and B's ``overrides``.

        A copy of the generator is stepped and solved; nothing of the stepper changes (no reach
        finding is filed, the IK's branch memory is restored).
        """
        saved_gen, saved_jt1, saved_reach = self.gen, dict(self._jt1), self.reach
        probe = saved_gen.copy()
        probe.step(*overrides)
        self.gen, self.reach = probe, ReachFindings()
        try:
            return self._solve()[2]
        finally:
            self.gen, self._jt1, self.reach = saved_gen, saved_jt1, saved_reach

    def to_goals_mm(self) -> tuple[float, float]:
        """How far A's and B's TCPs are from their goals now (mm)."""
        g = self.gen
        return math.dist(g.a, g.ra.goal), math.dist(g.b, g.rb.goal)

    def integral_pushes(self) -> tuple[float, float]:
        """The speed the corrector's integral term alone gives A's and B's TCP (mm/s): k |I| / T
        of the paper's PI on the distance change, its push once the distance is back."""
        return tuple(r.motion.gain * abs(r.i) / r.motion.integral_time for r in (self.gen.robot_a, self.gen.robot_b))

    def corrector_speeds(self) -> tuple[float, float]:
        """How fast the distance corrector alone moves A's and B's TCP in the next cycle (mm/s).

        The next step of a copy of the generator with both programmed speeds held at 0: what
        moves is the corrector's motion along the TCP line. Nothing of the stepper changes.
        """
        gen, dt = self.gen, self.cell.sample_time
        probe = gen.copy()
        probe.step(0.0)
        return math.dist(probe.a, gen.a) / dt, math.dist(probe.b, gen.b) / dt

    def cycle(self) -> Cycle:
        """Advance one sample time: generator, IK, checks."""
        if self.governor is not None:
            return self._governed_cycle()
        gen = self.gen
        own = self.overrides
        gen.step(*own)
        pose_a, pose_b, joints = self._solve()
        ok = self.checker.push(joints)
        dl = gen.dl
        ok = self.distance.note(gen.t, dl) and ok
        if self.clearance.push(joints):
            return Cycle(gen.t, pose_a, pose_b, joints, dl, ok, gen.done, self.override, overrides=own)
        found = tuple(f.violation() for f in self.clearance.new_findings())
        return Cycle(gen.t, pose_a, pose_b, joints, dl, False, gen.done, self.override, found, own)

    def _governed_cycle(self) -> Cycle:
        """The generator a horizon ahead (its samples to the governor), then the row it chose."""
        gov, gen, dt = self.governor, self.gen, self.cell.sample_time
        budget = self._raw_budget
        for _ in range(MAX_POINTS):
            if budget <= 0 or not gov.wanted():
                break
            k0 = gen.k
            if gov.stride == 1 or budget == 1:
                gen.step()
            else:  # the batch form: the same cycles bit for bit, a third of the cost
                run_batch(gen, min(gov.stride, budget), math.inf, self._scratch)
                del self._scratch[:]
            stride = gen.k - k0  # (the batch stops where the generator ends)
            budget -= stride
            pose_a, pose_b, joints = self._solve()
            gov.append(joints, (pose_a, pose_b), stride)
            if gen.done:
                gov.end()
        gov.advance(self.checker.last, self.checker.v, dt)
        joints, pose_a, pose_b = gov.at(gov.s)
        self._k += 1
        t = self._k * dt
        ok = self.checker.push(joints)
        ox, oy, oz = self._offset
        dl = math.dist(pose_a[:3], (pose_b[0] + ox, pose_b[1] + oy, pose_b[2] + oz)) - gen.l0
        ok = self.distance.note(t, dl) and ok
        share = min(1.0, gov.time_scale)
        self.override, self.overrides = share, (share, share)
        clear = self.clearance.push(joints)
        found = () if clear else tuple(f.violation() for f in self.clearance.new_findings())
        return Cycle(t, pose_a, pose_b, joints, dl, ok and clear, gov.done, share, found, (share, share), gov.time_scale)

    def violations(self) -> list[Violation]:
        """Close the checks (rest after the last row) and list every violation so far."""
        clearance = [f.violation() for f in self.clearance.finish().findings]
        return sort_violations(self.checker.finish() + self.reach.violations() + self.distance.violations() + clearance)
