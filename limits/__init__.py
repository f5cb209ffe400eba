"""One robot (and the station's geometry), with no knowledge of the planner.

:mod:`~limits.models` (paper Table 1, default limits), :mod:`~limits.kinematics` (eqs. 5-10),
:mod:`~limits.checks` (the one checker: every violation kind of docs/cell-format.md),
:mod:`~limits.binding`, :mod:`~limits.geometry`, :mod:`~limits.distances`,
:mod:`~limits.clearance`, and :mod:`~limits.tolerances` (every tolerance with its reason).
Nothing here imports :mod:`planner` (tests/test_architecture.py).
"""

if __name__ != "coordmotion.limits":  # one name for each module, so none is loaded twice
    raise ImportError("import coordmotion.limits, not limits: this project's modules live in the coordmotion namespace")

