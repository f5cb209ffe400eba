"""Repair before output: make the raw coordinated motion feasible, then verify it.

Order of the repairs (docs/cell-format.md, "Repairs"), each applied only where the raw motion
needs it, each listed in the report with its reason and its cost:

1. ``rigid-length`` (:mod:`planner.repair.rigid`): the TCPs moved onto the sphere of the
   initial distance where the corrector lets the distance drift beyond ``distance_tolerance``.
2. ``branch`` (:mod:`planner.repair.branches`): JT1 and JT4 taken whole turns further where a
   whole column leaves its range by a multiple of 360 deg.
3. ``joint-range`` (casadi/ipopt, :mod:`planner.repair.replan`): where a joint still leaves its
   range (or a pose is out of reach) mid-path, the path is bent as little as possible to stay
   inside, keeping start, goal and the rigid length.
3b. ``clearance`` (casadi/ipopt, :func:`planner.repair.replan.replan_clearance`): where the raw
   run (or the path step 3 bent) comes closer than the station's clearance, the input path is
   bent as little as possible to keep it (and the ranges), start, goal and rigid length kept;
   a pair too close at the start or goal, or no path found, is a no-go with no timing tried.
4. ``retime`` (TOPP-RA, :mod:`planner.repair.retime`) or ``jerk`` (:mod:`planner.repair.jerk`):
   one path parameter for both robots, so the pair keeps its relative geometry, under the pace
   cap of :mod:`planner.repair.pace` (no TCP faster than the larger of its programmed and its
   raw speed).
5. Verification (:func:`planner.verify.verify_program`): the sampled program is re-checked at
   its output period by the one checker, with the distance and the goals from FK of the written
   joints; where the check fails, the timing is redone with tighter limits, up to
   :data:`LIMIT_SCALES`. Only a program that passes is returned as the plan's program.

The stages build their pieces (repairs, violations, the program); the :class:`Plan` is made
once, at the end.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from coordmotion.limits.checks import PairLimits, Violation
from coordmotion.limits.clearance import clearance_violations
from coordmotion.limits.kinematics import IKStatus
from coordmotion.planner.cell import Cell
from coordmotion.planner.pair import joints_of_path, program_of_joints
from coordmotion.planner.repair.branches import choose_branches
from coordmotion.planner.repair.pace import binding_of, pace_cap, raw_speeds
from coordmotion.planner.repair.rigid import densify, rigid_length, task_path
from coordmotion.planner.report.reasons import clearance_pairs_text, reasons_for, violation_words
from coordmotion.planner.types import Plan, Progress, RawRun, Repair, RepairKind, RepairMethod, Status, TimingCost
from coordmotion.planner.verify import merge, verify_program

#: Limit scales tried in turn when the sampled program still breaks a limit after timing.
LIMIT_SCALES = (1.0, 0.99, 0.97, 0.94, 0.9, 0.8, 0.65, 0.5)
#: Kinds that timing can repair; the others need a different path.
TIMING_KINDS = ("velocity", "acceleration", "jerk")


def _position_problems(joints: np.ndarray, status: np.ndarray, limits: PairLimits) -> bool:
    outside = (joints < limits.position_min) | (joints > limits.position_max)
    return bool(outside.any() or (status != IKStatus.OK).any())


def repair_plan(cell: Cell, raw: RawRun, warnings: list[str], progress: Progress | None = None) -> Plan:
    """Repair the raw motion of ``cell`` and return a verified :class:`Plan`."""
    if not raw.reached:  # no path to repair: the generator did not get there
        return _no_go(cell, raw, warnings, [])
    repairs: list[Repair] = []
    limits = PairLimits.of(cell.robots["A"].limits, cell.robots["B"].limits)
    traj = raw.trajectory
    a, b, gamma = task_path(cell, traj)
    raw_grid = traj.t
    a, b, gamma, grid = densify(a, b, gamma, raw_grid)
    l0 = cell.initial_distance_mm
    drift = float(np.abs(traj.distance_change).max())
    if drift > cell.distance_tolerance:
        a, b = rigid_length(a, b, l0)
        repairs.append(Repair(
            RepairKind.REPLAN, method=RepairMethod.RIGID_LENGTH,
            reason=f"the corrector lets the TCP-TCP distance change by {drift:.3f} mm, over the "
                   f"{cell.distance_tolerance:g} mm tolerance; both TCPs moved onto the "
                   f"{l0:.3f} mm sphere about each other (at most {drift / 2:.3f} mm each)",
            max_shift_mm=round(drift / 2.0, 9),
        ))
    reach_ok = not any(v.kind in ("unreachable", "singular") for v in raw.violations)
    if grid is raw_grid and not repairs and reach_ok:  # the raw path itself: IK already done
        joints, status = traj.joints, np.zeros((traj.joints.shape[0], 2), dtype=np.int8)
    else:
        joints, status = joints_of_path(cell, a, b, gamma)
    joints, notes = choose_branches(joints, limits)
    repairs += [Repair(RepairKind.REPLAN, method=RepairMethod.BRANCH, reason=note) for note in notes]
    crowded = [v for v in raw.violations if v.kind == "clearance"]
    out_of_range = _position_problems(joints, status, limits)
    if crowded or out_of_range:
        path = replanned = (a, b, gamma)
        if out_of_range:  # where the ranges alone cannot be kept, the clearance on top cannot either
            replanned = _replan_ranges(cell, a, b, gamma, repairs, progress)
            joints = _joints_in_range(cell, replanned, limits)
            if joints is None:
                return _no_go(cell, raw, warnings, repairs)
            # the bent path may come too close where the raw one did not
            crowded = crowded or clearance_violations(cell.station, joints, cell.sample_time)
        if crowded:  # re-plan the input path keeping the clearance and the ranges at once
            replanned = _replan_clearance(cell, path, crowded, repairs, progress)
            joints = _joints_in_range(cell, replanned, limits)
            if joints is None:
                return _no_go(cell, raw, warnings, repairs)
        a, b, gamma = replanned
    plan = _timed(cell, raw, warnings, repairs, joints, grid, raw_speeds([a, b], grid), limits, progress)
    return _still_too_close(cell, plan) if crowded else plan


def _joints_in_range(cell, path, limits: PairLimits) -> np.ndarray | None:
    """The joint path (N, 8) of a re-planned task path (a, b, gamma) on its best branches, or
    None where there is no path or a joint still leaves its range (or a pose its reach)."""
    if path is None:
        return None
    joints, status = joints_of_path(cell, *path)
    joints, _ = choose_branches(joints, limits)
    return None if _position_problems(joints, status, limits) else joints


def _still_too_close(cell: Cell, plan: Plan) -> Plan:
    """A clearance re-plan whose timed, verified program still comes too close (between the
    path's samples) is a no-go whose first reason says so, in the re-plan's words."""
    close = [v for v in plan.final_violations if v.kind == "clearance"]
    if plan.go or not close:
        return plan
    lead = (f"no path found that keeps {cell.clearance:g} mm between {clearance_pairs_text(close)}: the "
            f"re-planned path, timed and verified at every row of the program, still comes too close")
    return dataclasses.replace(plan, reasons=(lead, *plan.reasons))


def _replan_ranges(cell, a, b, gamma, repairs: list[Repair], progress):
    """The joint-range re-plan (appends its repair entry); the new path, or None."""
    from coordmotion.planner.repair.replan import replan_ranges  # casadi is imported only where a path needs it

    if progress is not None:
        progress(f"{cell.name}: re-planning the path to keep every joint inside its range")
    result = replan_ranges(cell, a, b, gamma)
    repairs.append(Repair(RepairKind.REPLAN, method=RepairMethod.JOINT_RANGE, status=result.status,
                          reason="a joint leaves its range (or a pose is out of reach): "
                                 + result.message))
    if result.status != Status.OK:
        return None
    return result.a_in_za, result.b_in_za, result.gamma


def _replan_clearance(cell, path, crowded: list[Violation], repairs: list[Repair], progress):
    """The clearance re-plan of ``path`` (a, b, gamma), with the joint ranges kept too (appends
    its repair entry); the new path, or None."""
    from coordmotion.planner.repair.replan import replan_clearance  # casadi is imported only where a path needs it

    if progress is not None:
        progress(f"{cell.name}: re-planning the path to keep the clearance")
    result = replan_clearance(cell, *path)
    what = clearance_pairs_text(crowded)
    if result.status == Status.OK:
        reason = f"the path comes closer than the clearance ({what}); re-planned around: {result.message}"
    else:
        reason = (f"no path found that keeps {cell.clearance:g} mm between {what}: "
                  f"{result.message}")
    repairs.append(Repair(RepairKind.REPLAN, method=RepairMethod.CLEARANCE, status=result.status, reason=reason))
    if result.status != Status.OK:
        return None
    return result.a_in_za, result.b_in_za, result.gamma


def _no_go(cell: Cell, raw: RawRun, warnings, repairs: list[Repair]) -> Plan:
    """No program: the path itself is infeasible (or never ends); the reasons come from the
    raw checks, what no timing can fix where there is such."""
    geometric = [v for v in raw.violations if v.kind not in TIMING_KINDS]
    final = list(raw.violations) if not raw.reached else (geometric or list(raw.violations))
    reasons = reasons_for(cell, raw, final, raw.trajectory)
    failed = [r for r in repairs if r.method == RepairMethod.CLEARANCE and r.status != Status.OK]
    return Plan(cell, raw, None, final, repairs, warnings, [r.reason for r in failed[-1:]] + reasons)


def _timed(cell: Cell, raw: RawRun, warnings, repairs: list[Repair], joints: np.ndarray, grid: np.ndarray,
           speeds: np.ndarray, limits: PairLimits, progress) -> Plan:
    """Time the joint path for both robots at once under the pace cap of the path's raw TCP
    speeds (N-1, 2) mm/s and verify the sampled program."""
    from coordmotion.planner.repair import retime as retime_mod

    dt = cell.sample_time
    pace = pace_cap(speeds, [cell.robots[n].speed for n in "AB"])
    if np.all(joints == joints[0]):  # nothing moves (start = goal): the one row is the program
        program = program_of_joints(cell, joints[:1])
        final = verify_program(cell, program)
        return Plan(cell, raw, program if not final else None, final, repairs, warnings,
                    reasons_for(cell, raw, final))
    has_jerk = limits.has_jerk
    kind = RepairKind.JERK if has_jerk else RepairKind.RETIME
    raw_duration = raw.trajectory.duration_s
    # one interpolant for the reference and every re-timing of the path (the jerk timing has its own)
    shared = retime_mod.path_interpolant(joints, grid)
    optimal = retime_mod.optimal_duration(joints, grid, limits.velocity, limits.acceleration, pace=pace,
                                          path=shared)
    last: list[Violation] = []
    failure = ""
    for scale in LIMIT_SCALES:
        if has_jerk:
            from coordmotion.planner.repair.jerk import jerk_limited

            timed = jerk_limited(joints, grid, limits.velocity, limits.acceleration, limits.jerk, dt,
                                 limit_scale=scale, pace=pace)
        else:
            timed = retime_mod.retime(joints, grid, limits.velocity, limits.acceleration, dt,
                                      limit_scale=scale, pace=pace, path=shared)
        if timed.status != Status.OK:
            failure = timed.message
            if timed.status == Status.INFEASIBLE:  # no timing of this path exists: tighter limits won't help
                break
            continue
        program = program_of_joints(cell, timed.joints_deg)
        last = verify_program(cell, program)
        geometric = [v for v in last if v.kind not in TIMING_KINDS]
        if geometric:  # the path itself is off (distance, goal, range): no timing will fix it
            failure = "the timed path breaks what timing cannot fix: " + "; ".join(
                violation_words(v) for v in geometric)
            break
        if progress is not None and last:
            progress(f"{cell.name}: the sampled program breaks {len(last)} limit(s) at scale {scale:g}; tightening")
        if not last:
            cost = TimingCost(
                duration_before_s=round(raw_duration, 9),
                duration_after_s=round(program.duration_s, 9),
                optimal_duration_s=round(optimal, 9) if math.isfinite(optimal) else None,
                optimal_under="joint velocity and acceleration limits and the pace cap (no jerk)",
                ratio_to_optimal=(round(program.duration_s / optimal, 6)
                                  if math.isfinite(optimal) and optimal > 0 else None),
                limit_scale=scale)
            method = ("TOPP-RA with a jerk budget, then time-window smoothing" if has_jerk
                      else "TOPP-RA (exact stage LPs), constant path acceleration per interval")
            repairs.append(Repair(kind, method=method, reason=_timing_reason(raw.violations), cost=cost))
            return Plan(cell, raw, program, [], repairs, warnings, [],
                        binding_of(cell, program, timed.path_s, grid, speeds))
    what = "jerk-limited timing" if has_jerk else "time re-parameterisation"
    repairs.append(Repair(kind, status=Status.FAILED,
                          reason=failure or f"the sampled program still breaks {len(last)} limit(s)"))
    final = last or merge(raw.violations)
    reasons = [f"no {what} of the path was found that meets every limit at the "
               f"{dt:g} s period ({failure or 'tightened down to ' + str(LIMIT_SCALES[-1])}); "
               f"the raw motion breaks these:"] + reasons_for(cell, raw, final, program if last else raw.trajectory)
    return Plan(cell, raw, None, final, repairs, warnings, reasons)


def _timing_reason(raw_violations: list[Violation]) -> str:
    timing = [v for v in raw_violations if v.kind in TIMING_KINDS]
    if not timing:
        return "the raw program starts and ends with a step in speed; the timing brings it from rest to rest"
    worst = max(timing, key=lambda v: v.peak / v.limit)
    return (f"the raw program breaks {len(timing)} velocity/acceleration/jerk limit(s), worst robot "
            f"{worst.robot} JT{worst.joint} {worst.kind} at {100 * worst.peak / worst.limit:.0f}% of its limit; "
            f"re-timed along the same path, no TCP faster than the larger of its programmed and its raw speed")
