"""coordmotion's Python API: load a cell, plan it, read the verdict, write the files, verify, step online.

    import planner
    cell = planner.load_cell("cells/paper_table2.toml")   # planner.CellError on bad input
    result = planner.plan(cell)                           # raw run -> repair -> verify
    result.go, result.reasons, result.program             # a frozen planner.Plan
    planner.write_plan(result, "out")                     # program.csv, report.json, A.as, ...
    planner.verify_program(cell, result.program)          # [] when every limit holds
    stepper = planner.OnlineStepper(cell)                 # one control cycle per .cycle()

The stages, lowest first (each imports only those below it): :mod:`limits` (one robot),
:mod:`planner.cell`, :mod:`planner.types`, :mod:`planner.generator`, :mod:`planner.pair`,
:mod:`planner.online`, :mod:`planner.report`, :mod:`planner.raw` and :mod:`planner.verify`,
:mod:`planner.repair`, :mod:`planner.export`, :mod:`planner.pipeline`. The names below are
imported on first use, so ``import planner.cell`` stays as cheap as that module.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # what a type checker sees (the package is typed: py.typed); at run time, _HOMES
    from limits.checks import Violation
    from planner.cell import Cell, CellError, load_cell, parse_cell
    from planner.export import OutputFolderError, plan_files, read_program_csv, write_folder, write_plan
    from planner.online import Cycle, OnlineStepper
    from planner.pipeline import plan
    from planner.report import to_dict, to_junit, to_text
    from planner.types import Plan, RawRun, Repair, RepairKind, Status, Trajectory
    from planner.verify import Verification, verify_csv, verify_program

#: Public name -> the module that defines it.
_HOMES = {
    "Cell": "planner.cell", "CellError": "planner.cell", "load_cell": "planner.cell", "parse_cell": "planner.cell",
    "Plan": "planner.types", "RawRun": "planner.types", "Repair": "planner.types", "RepairKind": "planner.types",
    "Status": "planner.types", "Trajectory": "planner.types",
    "Violation": "limits.checks",
    "plan": "planner.pipeline",
    "verify_program": "planner.verify", "verify_csv": "planner.verify", "Verification": "planner.verify",
    "OnlineStepper": "planner.online", "Cycle": "planner.online",
    "plan_files": "planner.export", "write_plan": "planner.export", "write_folder": "planner.export",
    "read_program_csv": "planner.export", "OutputFolderError": "planner.export",
    "to_dict": "planner.report", "to_text": "planner.report", "to_junit": "planner.report",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str) -> object:
    if name not in _HOMES:
        raise AttributeError(f"module 'planner' has no attribute {name!r}")
    value = getattr(importlib.import_module(_HOMES[name]), name)
    globals()[name] = value  # looked up once
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
