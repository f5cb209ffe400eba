"""The whole run for one cell: raw run -> repair -> verify -> Plan.

Data flows one way (docs/cell-format.md, "Output"): a :class:`~planner.cell.Cell` goes in, a
:class:`~planner.types.Plan` comes out (the raw trajectory, the final program, the report's
facts); the raw run is :mod:`planner.raw`, the repair :mod:`planner.repair`, the verification
:mod:`planner.verify`, and only :mod:`planner.export` writes files.
"""

from __future__ import annotations

from coordmotion.planner.cell import Cell
from coordmotion.planner.raw import generate_raw
from coordmotion.planner.repair import repair_plan
from coordmotion.planner.repair.pace import binding_of, raw_speeds
from coordmotion.planner.report.reasons import reasons_for, warnings_for
from coordmotion.planner.types import Plan, Progress
from coordmotion.planner.verify import merge, verify_program


def plan(cell: Cell, *, repair: bool = True, progress: Progress | None = None) -> Plan:
    """The whole pipeline for one cell; ``repair=False``: the verdict of the raw motion alone."""
    raw = generate_raw(cell, progress)
    warnings = warnings_for(cell, raw.trajectory)
    if repair:
        return repair_plan(cell, raw, warnings, progress)
    final = merge(raw.violations, verify_program(cell, raw.trajectory))
    program = None if final else raw.trajectory
    binding = ()
    if program is not None:  # the raw run itself, at its own pace
        traj = raw.trajectory
        tcp_paths = [traj.tcp[:, 0:3], traj.tcp[:, 4:7]]
        binding = binding_of(cell, traj, traj.t, traj.t, raw_speeds(tcp_paths, traj.t))
    return Plan(cell, raw, program, final, (), warnings, reasons_for(cell, raw, final, raw.trajectory), binding)
