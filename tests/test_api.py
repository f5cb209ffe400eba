"""The public API (coordmotion.planner): every name a public function takes or returns is
exported, the import itself stays cheap, verify_csv and verify_program give one result type."""

from __future__ import annotations

import inspect
import subprocess
import sys
import typing

import numpy as np

from coordmotion import cli, planner
from tests.helpers import FAST_CELL, ROOT


def _hints(obj) -> list:
    """The annotations of a public function, or of a class's fields, public methods and properties."""
    targets = [obj]
    if inspect.isclass(obj):
        targets += [m for k, m in vars(obj).items() if inspect.isfunction(m) and (not k.startswith("_") or k == "__init__")]
        targets += [p.fget for k, p in vars(obj).items() if isinstance(p, property) and not k.startswith("_")]
    public = {n: getattr(planner, n) for n in planner.__all__}
    return [h for f in targets
            for h in typing.get_type_hints(f, globalns={**vars(inspect.getmodule(f)), **public, "np": np}).values()]


def test_every_type_a_public_name_takes_or_returns_is_exported():
    seen, missing = set(), set()

    def walk(tp) -> None:
        for arg in typing.get_args(tp):
            walk(arg)
        if isinstance(tp, type) and tp.__module__.startswith("coordmotion") and tp not in seen:
            seen.add(tp)
            if tp.__name__ not in planner.__all__ or getattr(planner, tp.__name__) is not tp:
                missing.add(f"{tp.__module__}.{tp.__name__}")
            for hint in _hints(tp):
                walk(hint)

    for name in planner.__all__:
        obj = getattr(planner, name)
        if inspect.isclass(obj) or inspect.isfunction(obj):
            for hint in _hints(obj):
                walk(hint)
        else:  # a type alias (Cause, RepairCause, Progress)
            walk(obj)
    assert len(seen) > 20  # the walk reached the types (Plan, Repair, the causes, Cell, ...)
    assert not missing, sorted(missing)


def test_importing_the_api_loads_no_stage_and_no_numpy():
    code = ("import sys; import coordmotion.planner as p; "
            "print(sorted(m for m in sys.modules if m == 'numpy' or m.startswith('coordmotion.planner.')))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_verify_csv_reads_the_file_and_gives_verify_programs_result(planned, tmp_path, capsys):
    from coordmotion.planner.report import verification_text

    cell = planner.load_cell(FAST_CELL)
    status, out = planned(FAST_CELL)
    assert status == 0
    from_csv = planner.verify_csv(cell, out / "program.csv")
    from_program = planner.verify_program(cell, from_csv.program)
    assert type(from_csv) is type(from_program) is planner.Verification
    assert from_csv.go and from_program.go and from_csv.violations == from_program.violations == ()
    # cut to its first half: the goals are missed, found the same way by both
    rows = (out / "program.csv").read_text().splitlines()
    cut = tmp_path / "cut.csv"
    cut.write_text("\n".join(rows[:len(rows) // 2]) + "\n")
    short = planner.verify_csv(cell, cut)
    assert not short.go and short.violations == planner.verify_program(cell, short.program).violations
    assert {v.kind for v in short.violations} >= {"goal"}
    capsys.readouterr()
    assert cli.main(["verify", str(FAST_CELL), str(cut)]) == 1
    assert capsys.readouterr().out == verification_text(short) + "\n"
