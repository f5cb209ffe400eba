"""coordmotion's Python API: load a cell, plan it, read the verdict, write the files, verify, step online.

    from coordmotion import planner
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
imported on first use, so ``import coordmotion.planner.cell`` stays as cheap as that module.
"""

from __future__ import annotations


if __name__ != "coordmotion.planner":  # one name for each module, so none is loaded twice
    raise ImportError("import coordmotion.planner, not planner: this project's modules live in the coordmotion namespace")

import importlib

#: Public name -> the module that defines it.
_HOMES = {
    "Cell": "coordmotion.planner.cell", "CellError": "coordmotion.planner.cell", "load_cell": "coordmotion.planner.cell", "parse_cell": "coordmotion.planner.cell",
    "Plan": "coordmotion.planner.types", "RawRun": "coordmotion.planner.types", "Repair": "coordmotion.planner.types", "RepairKind": "coordmotion.planner.types",
    "Status": "coordmotion.planner.types", "Trajectory": "coordmotion.planner.types",
    "Violation": "coordmotion.limits.checks",
    "plan": "coordmotion.planner.pipeline",
    "verify_program": "coordmotion.planner.verify", "verify_csv": "coordmotion.planner.verify", "Verification": "coordmotion.planner.verify",
    "OnlineStepper": "coordmotion.planner.online", "Cycle": "coordmotion.planner.online",
    "plan_files": "coordmotion.planner.export", "write_plan": "coordmotion.planner.export", "write_folder": "coordmotion.planner.export",
    "read_program_csv": "coordmotion.planner.export", "OutputFolderError": "coordmotion.planner.export",
    "to_dict": "coordmotion.planner.report", "to_text": "coordmotion.planner.report", "to_junit": "coordmotion.planner.report",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str):
    if name not in _HOMES:
        raise AttributeError(f"module 'coordmotion.planner' has no attribute {name!r}")
    value = getattr(importlib.import_module(_HOMES[name]), name)
    globals()[name] = value  # looked up once
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
