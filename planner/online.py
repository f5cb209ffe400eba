"""The online loop: generator step, IK of both robots and the per-step checks, one cycle per call.

:class:`OnlineStepper` is what a real control loop would call every sample time: it advances the
paper's generator (:mod:`planner.generator`), maps both TCPs into their base frames (eqs. 1-4,
:mod:`planner.frames`), solves the ZD130S IK (eqs. 5-10, :mod:`limits.kinematics`) and checks the
new joint row with the online forms of the one checker (:mod:`limits.checks`: joint limits,
TCP-TCP distance, reach and singularity; :mod:`limits.clearance`: the station's clearance, arm-arm,
arm-obstacle and part-obstacle, reported at the cycle a pair first comes too close).

With ``governor=True`` it also slows itself down (:mod:`planner.governor`), so a loop that uses
it directly need not wait for an offline pass.
"""

from __future__ import annotations

from dataclasses import dataclass

from coordmotion.limits.checks import DistanceFinding, PairLimits, ReachFindings, StepChecker, Violation, sort_violations
from coordmotion.limits.clearance import ClearanceStepper
from coordmotion.limits.kinematics import ik_scalar_of
from coordmotion.planner.cell import Cell
from coordmotion.planner.frames import task2base_scalar_of
from coordmotion.planner.generator import CoordinatedGenerator, motions_in_za
from coordmotion.planner.governor import OVERRIDE_RATE, choose_override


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
    override: float
    clearance: tuple = ()  # Violations (kind "clearance") of the pairs first too close at this cycle


class OnlineStepper:
    """The pair's online loop. ``cycle()`` advances one sample time and returns a :class:`Cycle`."""

    def __init__(self, cell: Cell, governor: bool = False):
        self.cell = cell
        self.gen = CoordinatedGenerator(*motions_in_za(cell), cell.sample_time)
        self.limits = PairLimits.of(cell.robots["A"].limits, cell.robots["B"].limits)
        self.checker = StepChecker(self.limits, cell.sample_time)
        self.governor = governor
        self.override = 0.0 if governor else 1.0
        self._override_step = OVERRIDE_RATE * cell.sample_time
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

    def _solve(self) -> tuple[tuple, tuple, tuple]:
        g = self.gen
        a, b = g.a, g.b
        ox, oy, oz = self._offset
        ax, ay, az, gamma_a = a[0], a[1], a[2], g.gamma_a
        bx, by, bz, gamma_b = b[0] - ox, b[1] - oy, b[2] - oz, g.gamma_b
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

    def cycle(self) -> Cycle:
        """Advance one sample time: generator, IK, checks."""
        if self.governor:
            self.override = choose_override(self)
        gen = self.gen
        gen.step(self.override)
        pose_a, pose_b, joints = self._solve()
        ok = self.checker.push(joints)
        dl = gen.dl
        ok = self.distance.note(gen.t, dl) and ok
        if self.clearance.push(joints):
            return Cycle(gen.t, pose_a, pose_b, joints, dl, ok, gen.done, self.override)
        found = tuple(f.violation() for f in self.clearance.new_findings())
        return Cycle(gen.t, pose_a, pose_b, joints, dl, False, gen.done, self.override, found)

    def _solve_quiet(self):
        """:meth:`_solve` without filing reach findings (a look-ahead, not a cycle)."""
        reach = self.reach
        self.reach = ReachFindings()
        out = self._solve()
        self.reach = reach
        return out

    def violations(self) -> list[Violation]:
        """Close the checks (rest after the last row) and list every violation so far."""
        clearance = [f.violation() for f in self.clearance.finish().findings]
        return sort_violations(self.checker.finish() + self.reach.violations() + self.distance.violations() + clearance)
