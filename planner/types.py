"""The values the stages pass on: Trajectory, RawRun, Repair, Plan, and their statuses as enums.

Every result is a frozen dataclass built once: a stage builds its pieces, then the value
(docs/cell-format.md, "Output": Plan is what report.json and the written files are made of).
Statuses and repair kinds are :class:`enum.StrEnum`, so they print and serialise as the
contract's strings ("ok", "retime", ...) and compare equal to them.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, Callable

import numpy as np

from coordmotion.limits.checks import Violation

if TYPE_CHECKING:  # for annotations only: planner.cell is a stage below, not needed at run time
    from coordmotion.planner.cell import Cell

#: A progress callback: one line of text for a person watching a long run.
Progress = Callable[[str], None]


class Status(StrEnum):
    """How a solver stage (re-planning, timing) ended."""

    OK = "ok"
    INFEASIBLE = "infeasible"  # no solution exists: tighter limits or another try cannot help
    FAILED = "failed"  # none was found (iterations, a solver error)


class RepairKind(StrEnum):
    """report.json ``repairs[].kind`` (docs/cell-format.md, "Repairs")."""

    REPLAN = "replan"
    RETIME = "retime"
    JERK = "jerk"


class RepairMethod(StrEnum):
    """report.json ``repairs[].method`` of the path repairs."""

    RIGID_LENGTH = "rigid-length"
    BRANCH = "branch"
    JOINT_RANGE = "joint-range"
    CLEARANCE = "clearance"  # the path bent to keep the station's clearance (and the joint ranges)


@dataclass(frozen=True)
class Trajectory:
    """Rows at t = k * sample_time, k = 0..N-1, float64.

    joints: (N, 8) deg, A.jt1..A.jt4, B.jt1..B.jt4.
    tcp: (N, 8) mm and deg, A.x, A.y, A.z, A.gamma in ZA, then B.x, B.y, B.z, B.gamma in ZB.
    distance_change: (N,) mm, TCP-TCP distance minus its value at t = 0.
    """

    sample_time: float
    joints: np.ndarray
    tcp: np.ndarray
    distance_change: np.ndarray

    @property
    def t(self) -> np.ndarray:
        """Sample times (N,) in s."""
        return np.arange(self.joints.shape[0]) * self.sample_time

    @property
    def duration_s(self) -> float:
        return (self.joints.shape[0] - 1) * self.sample_time


@dataclass(frozen=True)
class RawRun:
    """The generator's trajectory before any repair, and what its online checks found."""

    trajectory: Trajectory
    violations: list[Violation]
    reached: bool  # both goals reached (and the distance settled) before max_duration
    diverged_at: float | None = None  # s: the corrector blew up (|dl| >= l0) and the run stopped


@dataclass(frozen=True)
class TimingCost:
    """What a successful timing repair cost: durations (s) and the time-optimal reference."""

    duration_before_s: float
    duration_after_s: float
    optimal_duration_s: float | None  # None where the optimum is not finite
    optimal_under: str
    ratio_to_optimal: float | None
    limit_scale: float


@dataclass(frozen=True)
class Repair:
    """One repair the plan applied (or tried): report.json ``repairs[]``.

    ``status`` is set where the repair can fail (re-planning, a timing that found nothing);
    ``max_shift_mm`` only for rigid-length, ``cost`` only for a timing that succeeded.
    """

    kind: RepairKind
    reason: str
    method: RepairMethod | str | None = None
    status: Status | None = None
    max_shift_mm: float | None = None
    cost: TimingCost | None = None


@dataclass(frozen=True)
class Plan:
    """What the pipeline produced for one cell, built once at the end of the run.

    ``program`` is the final, limit-respecting program, None where there is none; ``binding``
    the entries of report.json final.binding (what sets the cycle time).
    """

    cell: "Cell"
    raw: RawRun
    program: Trajectory | None
    final_violations: tuple[Violation, ...]
    repairs: tuple[Repair, ...] = ()
    warnings: tuple[str, ...] = ()
    reasons: tuple[str, ...] = ()
    binding: tuple[dict, ...] = ()

    def __post_init__(self):
        for name in ("final_violations", "repairs", "warnings", "reasons", "binding"):
            object.__setattr__(self, name, tuple(getattr(self, name)))

    @property
    def go(self) -> bool:
        return self.program is not None and not self.final_violations and not self.reasons
