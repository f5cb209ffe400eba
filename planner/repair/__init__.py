"""The repair stage: from the raw run to a verified program (:func:`repair_plan`).

Its modules, in the order the repair applies them: :mod:`~planner.repair.rigid`,
:mod:`~planner.repair.branches`, :mod:`~planner.repair.replan` (casadi, imported only where a
path needs it), :mod:`~planner.repair.retime` and :mod:`~planner.repair.jerk` under
:mod:`~planner.repair.pace`; :mod:`~planner.repair.run` puts them together. It imports nothing
above it: the pipeline calls it, the report and the checks are passed in as values.
What each repair is and reports: docs/cell-format.md, "Repairs".
"""

from coordmotion.planner.repair.run import LIMIT_SCALES, TIMING_KINDS, repair_plan

__all__ = ["LIMIT_SCALES", "TIMING_KINDS", "repair_plan"]
