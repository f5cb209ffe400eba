"""report.json: a Plan as the contract's JSON object (docs/cell-format.md, "report.json").

:func:`to_dict` builds the object; repairs (frozen :class:`~planner.types.Repair` values) become
the contract's dicts here and only here. No output carries NaN: :func:`json_ready` makes every
non-finite float null.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from coordmotion.limits.checks import peak_rates
from coordmotion.planner.cell import shown_path, shown_text
from coordmotion.planner.types import Plan, Repair

#: The version of the report objects (docs/cell-format.md 1.1.4); planner/schemas/report.schema.json
SCHEMA_ID = "coordmotion.report/1.1"


def peaks(joints: np.ndarray, sample_time: float) -> dict:
    """Peak |velocity|, |acceleration|, |jerk| per robot and joint of a program (M, 8)."""
    v, a, j = peak_rates(joints, sample_time)
    out = {}
    for i, name in enumerate("AB"):
        cols = slice(4 * i, 4 * i + 4)
        out[name] = {"velocity": [float(x) for x in v[cols]], "acceleration": [float(x) for x in a[cols]],
                     "jerk": [float(x) for x in j[cols]]}
    return out


def repair_dict(r: Repair) -> dict:
    """One repairs[] entry: kind, method, status, reason, then what the repair kind carries."""
    out: dict = {"kind": r.kind}
    if r.method is not None:
        out["method"] = r.method
    if r.status is not None:
        out["status"] = r.status
    out["reason"] = r.reason
    if r.max_shift_mm is not None:
        out["max_shift_mm"] = r.max_shift_mm
    if r.cost is not None:
        c = r.cost
        out.update(duration_before_s=c.duration_before_s, duration_after_s=c.duration_after_s,
                   optimal_duration_s=c.optimal_duration_s, optimal_under=c.optimal_under,
                   ratio_to_optimal=c.ratio_to_optimal, limit_scale=c.limit_scale)
    return out


def to_dict(plan: Plan) -> dict:
    """The spec's report.json object for one Plan."""
    cell = plan.cell
    raw = plan.raw.trajectory
    program = plan.program
    final: dict = {"violations": [v.as_dict() for v in plan.final_violations]}
    if program is not None:
        final["max_distance_error_mm"] = float(np.abs(program.distance_change).max())
        final["peak"] = peaks(program.joints, cell.sample_time)
        final["range_used"] = _ranges(program.joints)
        final["binding"] = list(plan.binding)
    else:
        final["max_distance_error_mm"] = None
        final["peak"] = None
        final["binding"] = []
    return json_ready({
        "schema": SCHEMA_ID,
        "cell": cell.name,
        "file": cell.path,
        "verdict": "go" if plan.go else "no-go",
        "duration_s": _r(program.duration_s) if program is not None else None,
        "raw": {
            "duration_s": _r(raw.duration_s),
            "reached": plan.raw.reached,
            "max_distance_error_mm": float(np.abs(raw.distance_change).max()),
            "violations": [v.as_dict() for v in plan.raw.violations],
            "peak": peaks(raw.joints, cell.sample_time),
        },
        "repairs": [repair_dict(r) for r in plan.repairs],
        "final": final,
        "limits": {n: cell.robots[n].limits.as_dict() for n in "AB"},
        "warnings": report_warnings(plan),
        "reasons": list(plan.reasons),
    })


def report_warnings(plan) -> list[str]:
    """The plan's warnings, and for each robot without a jerk limit the final program's peak
    jerk (finite differences at the output period): unchecked, it can be far beyond what a
    palletizer's drives take, and nothing else would say so."""
    out = list(plan.warnings)
    if plan.program is None:
        return out
    pk = peaks(plan.program.joints, plan.cell.sample_time)
    for name in "AB":
        if plan.cell.robots[name].limits.jerk is not None:
            continue
        jerk = pk[name]["jerk"]
        j = int(np.argmax(jerk))
        listed = ", ".join(f"{x:.3g}" for x in jerk)
        out.append(f"robot {name} has no jerk limit, so jerk is not checked: the program's peak jerk is "
                   f"{jerk[j]:.3g} deg/s^3 (JT{j + 1}; JT1..JT4: {listed} deg/s^3); set "
                   f"robots.{name}.limits.jerk to the arm's values to have it checked")
    return out


def error_dict(path, message: str) -> dict:
    """The report object of a cell file that could not be read or is invalid (verdict "error")."""
    return {
        "schema": SCHEMA_ID,
        "cell": shown_text(Path(os.fsdecode(path)).stem),
        "file": shown_path(path),
        "verdict": "error",
        "duration_s": None,
        "warnings": [],
        "reasons": [message],
    }


def _ranges(joints: np.ndarray) -> dict:
    return {n: {"min": [float(x) for x in joints[:, 4 * i:4 * i + 4].min(axis=0)],
                "max": [float(x) for x in joints[:, 4 * i:4 * i + 4].max(axis=0)]}
            for i, n in enumerate("AB")}


def _r(x: float) -> float:
    return round(float(x), 9)


def json_ready(d):
    """``d`` with every non-finite float made None: JSON has no NaN, and no output may carry one."""
    if isinstance(d, dict):
        return {k: json_ready(v) for k, v in d.items()}
    if isinstance(d, (list, tuple)):
        return [json_ready(v) for v in d]
    if isinstance(d, float) and not math.isfinite(d):
        return None
    return d
