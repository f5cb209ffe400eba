"""Kawasaki AS language programs that replay the final joint program, one per robot controller.

:func:`as_programs` turns ``plan.program`` (a :class:`~planner.types.Trajectory` sampled
every ``sample_time``) into ``{"A.as": ..., "B.as": ...}``; text only, the same text for the
same plan and settings. Where there is no final program (no-go) it returns ``{}``. What each
construct is, and where its form was found, is in docs/kawasaki-as.md; the checker for this
subset is :mod:`planner.export.as_parse`.

How the sampled program maps onto AS
------------------------------------
* Via points: a subset of the program's samples, the same instants for A and B, so segment k
  of both programs is planned to end at the same time. From t = 0 each segment is made as
  long as it can be such that joint-space linear interpolation stays within
  :data:`JOINT_TOLERANCE_DEG` of every sample of both robots, but never shorter than
  :data:`MIN_SEGMENT_S` (a segment the controller's own interpolation can follow) nor longer
  than :data:`MAX_SEGMENT_S`. Where the minimum wins, the tolerance is exceeded: what the
  via points really depart from the program is *computed* (joints, and TCP and object length
  through the forward kinematics) and printed in the header.
* Joint values inline, ``JMOVE #PPOINT(JT1, JT2, JT3, JT4, 0, 0)`` (deg): no joint variables,
  so nothing global on the controller that a second cell's program could overwrite. JT5 and
  JT6 are written 0, as a ZD130S controller stores its four-axis joint values.
* Timing: ``SPEED <t> S`` before each timed ``JMOVE``, the segment's motion time in s.
* Start handshake on each controller: clear ``done_out`` and ``ready_out``, move to the start
  (``BREAK``: wait until it is reached), set ``ready_out``, ``SWAIT ready_in`` (the partner's
  ready), run the timed motion, ``BREAK``, set ``done_out``, clear ``ready_out``. The ready bit
  stays set through the motion, so a partner that sees it late is not left waiting.
* Names: one program per robot, ``<cell>_<robot><hash>`` within the 15 characters of an AS
  name: the first characters of the cell name (letters, digits, ``_``) and a hash of the
  pair's whole content (cell name, both robots' via points and times, signals, tool), the
  same hash in A and B so the two files are seen to belong together.
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coordmotion.limits.tolerances import AS_VIA_TOLERANCE_DEG as JOINT_TOLERANCE_DEG
from coordmotion.limits.tolerances import STEP_COUNT_SLACK
from coordmotion.planner.cell import wrap_words
from coordmotion.planner.controllers import Controllers, Payload, Tool
from coordmotion.planner.pair import tcp_of_joints
from coordmotion.planner.version import VERSION

#: Longest segment between via points (s): keeps the controller's own speed profile local, so
#: a slip in one segment shows up at the next via point instead of after many seconds.
MAX_SEGMENT_S = 0.5
#: Shortest segment between via points (s). No source found states a D controller's
#: interpolation period; robot controllers interpolate every few milliseconds, and 0.1 s is an
#: order of magnitude above that, so every segment spans many of the controller's own
#: interpolation cycles. The price, a coarser replay, is computed and printed in each header.
MIN_SEGMENT_S = 0.1
#: Decimals printed for joint values (deg) and for motion times (s).
JOINT_DECIMALS = 4
TIME_DECIMALS = 4
#: Decimals of the stated departure from the program: deg, then mm (rounded up, never down).
DEVIATION_DEG_DECIMALS = 4
DEVIATION_MM_DECIMALS = 3
#: ACCURACY of every motion (mm): the smallest whole millimetre.
ACCURACY_MM = 1
#: Speed (% of maximum) of the untimed first move to the program's start.
APPROACH_SPEED_PERCENT = 10
#: Width of the program's comment lines (characters), to stay readable on a pendant.
_COMMENT_WIDTH = 88
#: AS names (programs, variables): at most 15 characters, a letter first.
AS_NAME_MAX = 15
#: Hex digits of the content hash in a program name: two different contents share a name
#: with probability 16**-7 (4e-9) per pair of cells.
HASH_CHARS = 7
#: Joints a ZD130S controller stores per joint value beyond the robot's four (written as 0).
UNUSED_AXES = 2


@dataclass(frozen=True)
class Departure:
    """How far the via points, linear in joints between them as timed, depart from the program.

    joints_deg: (2, 4) max |error| per robot and joint JT1..JT4 (deg); tcp_mm: (2,) max TCP
    position error per robot (mm, forward kinematics); object_mm: max change of the TCP-TCP
    distance against the program's (mm).
    """

    joints_deg: np.ndarray
    tcp_mm: np.ndarray
    object_mm: float


def as_programs(plan, controllers: Controllers | None = None,
                tools: dict[str, Tool | None] | None = None,
                payloads: dict[str, Payload | None] | None = None) -> dict[str, str]:
    """``{"A.as": text, "B.as": text}``: an AS program per robot replaying ``plan.program``.

    ``plan`` is a :class:`planner.types.Plan`; joints in deg, times in s. ``controllers``
    (handshake signals), ``tools`` and ``payloads`` (per robot name) come from the cell's
    optional keys (:mod:`planner.controllers`). Left out, they are taken from the cell where
    it carries them (``cell.controllers``, ``cell.robots[X].tool`` and ``.payload``), else the
    placeholder handshake and no tool or payload. ``{}`` where ``plan.program`` is None.
    """
    program = plan.program
    if program is None:
        return {}
    cell = plan.cell
    controllers = controllers or cell.controllers
    if tools is None:
        tools = {n: r.tool for n, r in cell.robots.items()}
    if payloads is None:
        payloads = {n: r.payload for n, r in cell.robots.items()}
    tools = {n: t for n, t in tools.items() if t is not None}
    payloads = {n: p for n, p in payloads.items() if p is not None}
    vias = via_indices(program.joints, program.sample_time, min_segment_s=MIN_SEGMENT_S)
    ticks = np.round(vias * program.sample_time * 10 ** TIME_DECIMALS).astype(np.int64)
    printed = np.round(program.joints[vias], JOINT_DECIMALS) + 0.0  # + 0.0: no "-0.0000"
    departure = departure_of(cell, program, ticks / 10 ** TIME_DECIMALS, printed)
    digest = _digest(cell.name, ticks, printed, controllers, tools)
    names = program_names(cell.name, digest)
    pair = _Pair(plan, names, ticks, printed, departure, controllers, tools, payloads)
    return {f"{name}.as": pair.text(name) for name in "AB"}


def via_indices(joints: np.ndarray, sample_time: float,
                tolerance_deg: float = JOINT_TOLERANCE_DEG,
                max_segment_s: float = MAX_SEGMENT_S,
                min_segment_s: float = 0.0) -> np.ndarray:
    """Sample indices (K,) of the via points of a program ``joints`` (N, J) in deg.

    Increasing, first 0 and last N - 1. Each segment is the longest from its start whose
    linear interpolation stays within ``tolerance_deg`` of every sample in between (every
    column), capped at ``max_segment_s`` and at least ``min_segment_s`` (and one sample
    period); where the minimum is longer than the tolerance allows, the minimum wins. A short
    remainder at the end is shared with the segment before it so that both keep the minimum
    (or, where they cannot, merged into one; needs ``2 * min_segment_s <= max_segment_s``).
    """
    joints = np.asarray(joints, dtype=np.float64)
    n = joints.shape[0]
    if n == 0:
        raise ValueError("a program needs at least one sample, got 0 rows")
    if tolerance_deg <= 0.0:
        raise ValueError(f"tolerance_deg must be > 0, got {tolerance_deg!r}")
    if 2.0 * min_segment_s > max_segment_s:
        raise ValueError(f"min_segment_s ({min_segment_s}) must be at most half of max_segment_s ({max_segment_s})")
    max_len = max(1, int(np.floor(max_segment_s / sample_time + STEP_COUNT_SLACK)))
    min_len = max(1, int(np.ceil(min_segment_s / sample_time - STEP_COUNT_SLACK)))

    def fits(i: int, j: int) -> bool:
        s = (np.arange(j - i + 1, dtype=np.float64) / (j - i))[:, None]
        line = joints[i] + s * (joints[j] - joints[i])
        return bool(np.max(np.abs(line - joints[i:j + 1])) <= tolerance_deg)

    out = [0]
    i = 0
    while i < n - 1:
        last = min(i + max_len, n - 1)
        good = min(i + min_len, last)  # at least the minimum, fitting or not
        probe = i + 2 * (good - i)
        while probe <= last and fits(i, probe):
            good, probe = probe, i + 2 * (probe - i)
        bad = min(probe, last + 1)
        while bad - good > 1:
            mid = (good + bad) // 2
            if fits(i, mid):
                good = mid
            else:
                bad = mid
        out.append(good)
        i = good
    if len(out) > 2 and out[-1] - out[-2] < min_len:
        both = out[-1] - out[-3]
        if both >= 2 * min_len:
            out[-2] = out[-1] - min_len
        else:
            del out[-2]
    return np.asarray(out, dtype=np.int64)


def departure_of(cell, program, via_t: np.ndarray, via_q: np.ndarray) -> Departure:
    """How far the via points ``via_q`` (K, 8) deg at ``via_t`` (K,) s, interpolated linearly in
    joint space, depart from ``program`` at its own samples: per joint, per TCP (forward
    kinematics) and in the object's length (TCP-TCP distance in ZA)."""
    t = program.t
    line = np.column_stack([np.interp(t, via_t, via_q[:, j]) for j in range(via_q.shape[1])])
    joints = np.abs(line - program.joints).max(axis=0).reshape(2, 4)
    line_a, line_b = tcp_of_joints(cell, line)
    prog_a, prog_b = tcp_of_joints(cell, program.joints)
    tcp = np.array([np.linalg.norm(line_a[:, :3] - prog_a[:, :3], axis=1).max(),
                    np.linalg.norm(line_b[:, :3] - prog_b[:, :3], axis=1).max()])
    length_line = np.linalg.norm(line_b[:, :3] + cell.b_in_a - line_a[:, :3], axis=1)
    length_prog = np.linalg.norm(prog_b[:, :3] + cell.b_in_a - prog_a[:, :3], axis=1)
    return Departure(joints, tcp, float(np.abs(length_line - length_prog).max()))


def program_names(cell_name: str, digest: str) -> dict[str, str]:
    """The two program names of a cell, ``<cell>_<robot><hash>`` (15 characters at most)."""
    return {name: as_name(cell_name, f"_{name.lower()}{digest[:HASH_CHARS]}") for name in "AB"}


def as_name(text: str, suffix: str) -> str:
    """A valid AS name (letters, digits, ``_``; a letter first; <= 15 chars) ending in ``suffix``."""
    base = re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_") or "plan"
    if not base[0].isalpha():
        base = "c" + base
    return base[: AS_NAME_MAX - len(suffix)].rstrip("_") + suffix


def printable(text: str) -> str:
    """``text`` with every character outside printable ASCII escaped (``\\n``, ``\\xe9``): what
    goes into a program's comment can neither end the line nor confuse a controller's reader."""
    return "".join(c if " " <= c <= "~" else c.encode("unicode_escape").decode("ascii") for c in text)


def _digest(cell_name: str, ticks: np.ndarray, printed: np.ndarray, controllers: Controllers,
            tools: dict) -> str:
    content = [cell_name, ticks.tobytes().hex(), printed.round(JOINT_DECIMALS).tobytes().hex(),
               repr(sorted(controllers.handshakes.items())), repr(sorted(tools.items()))]
    return hashlib.sha256("\n".join(content).encode("utf-8")).hexdigest()


def _ceil(value: float, decimals: int) -> str:
    scale = 10 ** decimals
    return f"{math.ceil(value * scale - 1e-9) / scale:.{decimals}f}"


class _Pair:
    """The text of both programs of one plan (shared via points, names and departure)."""

    def __init__(self, plan, names, ticks, printed, departure, controllers, tools, payloads):
        self.plan, self.names, self.ticks, self.printed = plan, names, ticks, printed
        self.departure, self.controllers = departure, controllers
        self.tools, self.payloads = tools, payloads

    def text(self, name: str) -> str:
        i = "AB".index(name)
        q = self.printed[:, 4 * i: 4 * i + 4]
        hs = self.controllers.handshakes[name]
        tool = self.tools.get(name)
        scale = 10 ** TIME_DECIMALS
        times = [f"{d / scale:.{TIME_DECIMALS}f}" for d in np.diff(self.ticks)]
        points = ["#PPOINT(" + ", ".join(f"{v:.{JOINT_DECIMALS}f}" for v in row)
                  + ", 0" * UNUSED_AXES + ")" for row in q]
        lines = [f".PROGRAM {self.names[name]}()"]
        lines += [f"  ; {h}" for line in self._header(name, q) for h in wrap_words(line, _COMMENT_WIDTH)]
        lines += [
            f"  SIGNAL -{hs.done_out}  ; done off: a new cycle",
            f"  SIGNAL -{hs.ready_out}  ; not ready until at the start point",
        ]
        if tool is not None:
            lines.append("  TOOL TRANS(" + ", ".join(f"{v:.3f}" for v in tool.trans) + ")")
        lines += [
            "  CP ON",
            f"  ACCURACY {ACCURACY_MM} ALWAYS",
            "  ACCEL 100 ALWAYS",
            "  DECEL 100 ALWAYS",
            f"  SPEED {APPROACH_SPEED_PERCENT} ALWAYS",
            f"  JMOVE {points[0]}  ; approach the start, t = 0 (untimed)",
            "  BREAK",
            f"  SIGNAL {hs.ready_out}  ; at the start: ready",
            f"  SWAIT {hs.ready_in}  ; wait for robot {'B' if name == 'A' else 'A'} ready",
        ]
        for k in range(1, len(points)):
            lines.append(f"  SPEED {times[k - 1]} S")
            lines.append(f"  JMOVE {points[k]}  ; t = {self.ticks[k] / scale:.{TIME_DECIMALS}f} s")
        lines += [
            "  BREAK",
            f"  SIGNAL {hs.done_out}  ; done",
            f"  SIGNAL -{hs.ready_out}",
            ".END",
        ]
        return "\n".join(lines) + "\n"

    def _header(self, name: str, q: np.ndarray) -> list[str]:
        cell, program = self.plan.cell, self.plan.program
        robot = cell.robots[name]
        other = "B" if name == "A" else "A"
        hs, hs_other = self.controllers.handshakes[name], self.controllers.handshakes[other]
        seg = np.diff(self.ticks) / 10 ** TIME_DECIMALS
        d = self.departure
        i = "AB".index(name)
        joints_text = ", ".join(f"JT{j + 1} {_ceil(v, DEVIATION_DEG_DECIMALS)}" for j, v in enumerate(d.joints_deg[i]))
        still = int(np.sum(np.all(np.diff(q, axis=0) == 0.0, axis=1))) if len(q) > 1 else 0
        out = [
            f"Generated by coordmotion {VERSION} for cell '{printable(cell.name)}' "
            f"({printable(Path(cell.path).name)}), robot {name} ({robot.model.name}); its partner "
            f"program is {self.names[other]} on robot {other}'s controller.",
            "Joints JT1..JT4 in deg in this tool's joint convention (docs/cell-format.md: JT2 from "
            "the vertical, JT3 absolute from the horizontal, gamma = JT1 + JT4), JT5 and JT6 written "
            "0; check at the first point that the pendant shows the same values.",
            f"{len(q)} via points, {program.duration_s:.{TIME_DECIMALS}f} s in {len(seg)} timed JMOVE "
            f"segments (SPEED ... S: motion time in s)"
            + (f" of {seg.min():.{TIME_DECIMALS}f} .. {seg.max():.{TIME_DECIMALS}f} s, {still} without "
               "motion of this robot" if len(seg) else "")
            + f"; segments {MIN_SEGMENT_S:g} .. {MAX_SEGMENT_S:g} s, within "
            f"{JOINT_TOLERANCE_DEG:g} deg of the program where that minimum allows.",
            f"Departs from program.csv (linear in joints between the via points, as timed): at most "
            f"{joints_text} deg; TCP {_ceil(d.tcp_mm[i], DEVIATION_MM_DECIMALS)} mm; object length "
            f"{_ceil(d.object_mm, DEVIATION_MM_DECIMALS)} mm. The controller's blending (CP ON, "
            f"ACCURACY {ACCURACY_MM}) may round each via point by up to {ACCURACY_MM} mm more.",
            f"Start handshake: output {hs.ready_out} = ready, input {hs.ready_in} = robot {other} "
            f"ready (wire it to robot {other}'s output {hs_other.ready_out}), output {hs.done_out} = "
            "done"
            + ("; PLACEHOLDER signal numbers: set [controllers." + name + "] in the cell."
               if name in self.controllers.placeholder else ", from the cell's [controllers."
               + name + "].")
            + " The robots leave their start points within the controllers' signal scan of each "
            "other (no source found states it). After an aborted run turn both ready outputs off "
            "before restarting either: a partner's ready left on lets this robot start alone.",
        ]
        tool, payload = self.tools.get(name), self.payloads.get(name)
        out.append("Tool: " + ("TOOL TRANS below, from the cell (it moves the point ACCURACY is measured "
                               "at; joint moves do not depend on it)." if tool is not None
                               else "none set; the controller's current TOOL stays in force."))
        if payload is not None:
            cx, cy, cz = payload.centre_of_gravity_mm
            out.append(f"Payload {payload.mass_kg:g} kg, centre of gravity ({cx:g}, {cy:g}, {cz:g}) mm: "
                       "NOT written as an instruction (no source confirms the form of AS's load "
                       "instruction); enter it in the controller's load settings before running.")
        out.append("Instruction forms: as found in a ZD130S controller's saved programs and in public AS "
                   "programs, not in the AS manual (its instruction pages could not be read here; "
                   "docs/kawasaki-as.md lists each form and its source). SPEED ... S was seen in one "
                   "public program only: check that the controller accepts it.")
        out.append("NOT TRIED ON A CONTROLLER: run it on a simulator (K-ROSET) or at reduced speed first. "
                   "Times hold at monitor speed 100 % only; the controller runs each segment with its "
                   "own speed profile, so the limits checked at every sample do not carry over.")
        return out
