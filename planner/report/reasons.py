"""Why a plan is no-go, in words a cell engineer can act on: one line per violation, root cause first.

The reasons of report.json (docs/cell-format.md, "reasons"): :func:`reason_text` turns one
:class:`~limits.checks.Violation` into a sentence naming the robot, the joint, the value and
what to change; :func:`reasons_for` ranks them (what no timing can fix first).
"""

from __future__ import annotations

from coordmotion.limits.checks import Violation
from coordmotion.limits.tolerances import GOAL_GAMMA_WARNING_DEG, GOAL_REACHED_MM
from coordmotion.planner.cell import Cell
from coordmotion.planner.generator import corrector_off, corrector_radius, goal_mismatch_mm
from coordmotion.planner.types import RawRun, Trajectory

#: The unit of each violation kind's peak and limit.
UNIT = {"position": "deg", "velocity": "deg/s", "acceleration": "deg/s^2", "jerk": "deg/s^3",
        "unreachable": "mm", "singular": "mm", "distance": "mm", "goal": "mm", "clearance": "mm"}

#: A share of a limit above this is said as a factor, with the speed that would work (200 %).
FAR_OVER_SHARE = 2.0
#: How a uniform slow-down by a factor s of the programmed speeds scales each rate: velocity
#: with s, acceleration with s^2, jerk with s^3 (the same path, time stretched by 1/s).
_RATE_POWER = {"velocity": 1, "acceleration": 2, "jerk": 3}


def slow_down_factor(v: Violation) -> float:
    """The uniform slow-down s (<= 1) of the programmed speeds that brings ``v``'s peak to its
    limit: peak * s^p = limit, p the power of its rate (_RATE_POWER)."""
    return (v.limit / v.peak) ** (1.0 / _RATE_POWER[v.kind])


def _far_over_text(cell: Cell, v: Violation, violations) -> str:
    """"needs 194x the limit", and the programmed speeds a uniform slow-down would make feasible:
    the smallest factor over every rate violation given (the binding one)."""
    ratio = v.peak / v.limit
    needs = f"needs {ratio:.0f}x" if ratio >= 10 else f"needs {ratio:.1f}x"
    lost = [w for w in violations if w.kind in ("unreachable", "singular") and w.robot == v.robot]
    if lost:  # the joints jump where the IK has no pose: no slow-down helps, the path must change
        return (f"{needs} the limit {v.limit:g} {UNIT[v.kind]}, where robot {v.robot}'s path has no "
                f"joint solution ({lost[0].kind} from t = {lost[0].t_first:.3f} s): move the path, "
                "not the speed")
    rates = [w for w in (*violations, v) if w.kind in _RATE_POWER and w.peak > w.limit > 0]
    binding = min(rates, key=slow_down_factor)
    s = slow_down_factor(binding)
    speeds = ", ".join(f"robot {n} {cell.robots[n].speed * s:.3g} mm/s (programmed {cell.robots[n].speed:g})"
                       for n in "AB")
    return needs + (
        f" the limit {v.limit:g} {UNIT[v.kind]}: the programmed speed is far above what the joints "
        f"allow; a uniform slow-down to {s:.3g} of the programmed speeds would meet the limits "
        f"({speeds}; velocity scales with the factor, acceleration with its square, jerk with its "
        f"cube; binding: robot {binding.robot} JT{binding.joint} {binding.kind})")


#: The order reasons are given in: what no timing can fix first, then in time order.
REASON_PRIORITY = ("goal", "unreachable", "singular", "position", "distance", "clearance", "velocity",
                   "acceleration", "jerk")


def body_name(robot: str | None) -> str:
    """A clearance pair's body in words: "robot A", "the part", "obstacle 'pallet'"."""
    if robot is None:
        return "the part"
    if robot.startswith("obstacle:"):
        return f"obstacle '{robot.split(':', 1)[1]}'"
    return f"robot {robot}"


def clearance_text(cell: Cell, v: Violation, program: Trajectory | None = None) -> str:
    """A clearance violation: which bodies, when, the TCPs there (from ``program``), by how much."""
    touch = "touch or overlap" if v.peak <= 0.0 else f"come {v.peak:.1f} mm apart"
    text = (f"{body_name(v.robot)} and {body_name(v.against)} {touch} (first under the clearance at "
            f"t = {v.t_first:.3f} s); the cell asks for clearance = {v.limit:g} mm, "
            f"{v.limit - v.peak:.1f} mm more")
    if program is not None:
        row = min(int(round(v.t_first / cell.sample_time)), program.tcp.shape[0] - 1)
        a, b = program.tcp[row, 0:3], program.tcp[row, 4:7]
        text += (f"; there TCP A is at ({a[0]:.0f}, {a[1]:.0f}, {a[2]:.0f}) mm in ZA, TCP B at "
                 f"({b[0]:.0f}, {b[1]:.0f}, {b[2]:.0f}) mm in ZB")
    return text + "; move the path, the obstacle or the task frames"


def clearance_pairs_text(violations) -> str:
    """The pairs of clearance violations in words, each once: "robot B and obstacle 'post', the part and ..."."""
    seen = dict.fromkeys(f"{body_name(v.robot)} and {body_name(v.against)}" for v in violations
                         if v.kind == "clearance")
    return ", ".join(seen)


def violation_words(v: Violation) -> str:
    """A violation's subject and kind in a few words: "robot B JT2 position", "the part and
    obstacle 'crate' clearance" (never "None": the part has no robot)."""
    if v.kind == "clearance":
        return f"{body_name(v.robot)} and {body_name(v.against)} clearance"
    return f"{v.robot}{' JT%d' % v.joint if v.joint else ''} {v.kind}"



def reason_text(cell: Cell, v: Violation, violations=(), program: Trajectory | None = None) -> str:
    """One violation in words a cell engineer can act on; ``violations``, all of the program's,
    let a limit far exceeded name the slow-down that would meet every one of them; ``program``
    (optional) lets a clearance reason give the TCP positions where it happens."""
    if v.kind == "clearance":
        return clearance_text(cell, v, program)
    r = cell.robots[v.robot]
    at = f"at t = {v.t_first:.3f} s"
    if v.kind == "position":
        j = v.joint - 1
        lo, hi = r.limits.position_min[j], r.limits.position_max[j]
        side = "above" if v.peak > hi else "below"
        return (f"robot {v.robot} JT{v.joint} needs {v.peak:.2f} deg (first outside its range {at}); "
                f"its range is {lo:g}..{hi:g} deg, {abs(v.peak - v.limit):.2f} deg {side} it")
    if v.kind in ("velocity", "acceleration", "jerk"):
        share = 100.0 * v.peak / v.limit
        head = f"robot {v.robot} JT{v.joint} {v.kind} reaches {v.peak:.1f} {UNIT[v.kind]} (first over the limit {at})"
        if v.peak > FAR_OVER_SHARE * v.limit:
            return f"{head}, {_far_over_text(cell, v, violations)}"
        return f"{head}, {share:.0f}% of its limit {v.limit:g} {UNIT[v.kind]}"
    if v.kind == "unreachable":
        what = "farther than" if v.peak > v.limit else "nearer than"
        return (f"robot {v.robot} cannot reach its TCP pose {at}: the wrist is {v.peak:.1f} mm from the "
                f"shoulder, {what} the arm's {v.limit:g} mm; move the task frame or the path")
    if v.kind == "singular":
        return (f"robot {v.robot} passes {v.peak:.2f} mm from its JT1 axis {at} (singular below "
                f"{v.limit:g} mm): JT1 is undefined there; move the path away from the base axis")
    if v.kind == "distance":
        text = (f"the TCP-TCP distance changes by {v.peak:.4g} mm (first over {at}); "
                f"the carried object allows {v.limit:g} mm (distance_tolerance)")
        if corrector_off(cell):
            text += "; gain = 0 on both robots: there is no distance corrector"
        elif not corrector_radius(cell) < 1.0:
            text += "; the corrector is unstable at this sample time: lower the gains or the sample time"
        return text
    if v.kind == "goal" and v.at_start:
        return (f"robot {v.robot}'s program does not start at its start pose: its first row is "
                f"{v.peak:.3f} mm from it (FK of the joints)")
    if v.kind == "goal":
        if v.t_first < cell.max_duration - 0.5 * cell.sample_time:  # the motion ended, the arm missed
            return (f"robot {v.robot}'s joints end {v.peak:.3f} mm from its goal (at t = {v.t_first:.3f} s): "
                    f"the arm cannot follow the programmed TCP path to the end; see the other reasons")
        text = (f"robot {v.robot} does not reach its goal within max_duration = {cell.max_duration:g} s "
                f"({v.peak:.3f} mm short at t = {v.t_first:.3f} s)")
        mismatch = goal_mismatch_mm(cell)
        if mismatch > 3 * GOAL_REACHED_MM:
            text += (f": the goals are {mismatch:.3f} mm nearer or farther apart than the start TCPs, "
                     f"so the rigid object cannot be at both goals; move one goal")
        elif v.peak < 1.0:
            text += (": the corrector's integral is still settling (the generator ends only within "
                     f"{GOAL_REACHED_MM:g} mm of both goals with the distance settled); raise max_duration, "
                     "or the gains, or shorten integral_time")
        return text
    return f"robot {v.robot} {v.kind} at t = {v.t_first:.3f} s"


def reasons_for(cell: Cell, raw: RawRun, final_violations, program: Trajectory | None = None) -> list[str]:
    """Why no-go (empty for go), the root cause first: a diverged corrector, then the final
    violations by :data:`REASON_PRIORITY` and time; ``program``, the one they were found in
    (if given), places clearance findings by its TCPs."""
    ranked = sorted(final_violations, key=lambda v: (REASON_PRIORITY.index(v.kind), v.t_first))
    if raw.diverged_at is None:
        return [reason_text(cell, v, ranked, program) for v in ranked]
    first = (f"the distance corrector diverged: the TCP-TCP distance changed by as much as the object "
             f"is long at t = {raw.diverged_at:.3f} s and the run was stopped; at sample_time = "
             f"{cell.sample_time:g} s the PI corrector is unstable (spectral radius "
             f"{corrector_radius(cell):.3f}): lower the gains or the sample time")
    return [first] + [reason_text(cell, v, ranked, program) for v in ranked if v.kind != "goal"]


def warnings_for(cell: Cell, traj: Trajectory) -> list[str]:
    """Warnings for a goal gamma the object's line does not reach (spec: > 0.5 deg off) and
    for a distance corrector that cannot settle at the cell's sample time."""
    out = []
    radius = corrector_radius(cell)
    if corrector_off(cell):  # radius 1 exactly: nothing corrects, nothing is amplified either
        out.append("no distance corrector: gain = 0 on both robots, so only the programmed paths "
                   "keep the object's length")
    elif not radius < 1.0:  # NaN (absurd gains or times) counts as unstable
        out.append(
            f"the distance corrector is unstable at sample_time = {cell.sample_time:g} s (spectral "
            f"radius {radius:.3f} >= 1; (k_A + k_B) * sample_time = "
            f"{(cell.robots['A'].gain + cell.robots['B'].gain) * cell.sample_time:.3g}, keep it well "
            f"under 2): lower the gains or the sample time")
    for i, name in enumerate("AB"):
        wanted = cell.robots[name].goal_gamma
        if wanted is None:
            continue
        final = float(traj.tcp[-1, 4 * i + 3])
        off = (final - wanted + 180.0) % 360.0 - 180.0
        if abs(off) > GOAL_GAMMA_WARNING_DEG:
            out.append(
                f"robot {name}: the goal gamma {wanted:g} deg is not reached; the orientation follows "
                f"the line between the TCPs and ends at {final:.2f} deg ({off:+.2f} deg off)"
            )
    return out
