"""Causes are data: the verdict is computed from them, never from words, and only planner.report
words them (an import contract keeps the stages from importing it)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from coordmotion.planner.cell import load_cell
from coordmotion.planner.pipeline import plan
from coordmotion.planner.report import to_dict
from tests.helpers import FIXTURES, ROOT

#: A go (a 4 s move) and a no-go (a joint out of its range); both plan in a fraction of a second.
CELLS = {"go": FIXTURES / "good" / "slow_pair.toml", "no-go": FIXTURES / "good" / "joint_out_of_range.toml"}
#: The functions that make the words of reasons, repairs and warnings.
WORDING = ("reason_text", "cause_text", "repair_reason", "clearance_text", "verification_reasons")


@pytest.fixture(scope="module")
def plans():
    return {name: plan(load_cell(path)) for name, path in CELLS.items()}


def _patch_everywhere(monkeypatch, module, name: str, value) -> None:
    """``module.name`` replaced by ``value`` in every planner module that bound it at import."""
    original = getattr(module, name)
    for m in list(sys.modules.values()):
        if getattr(m, "__name__", "").startswith("coordmotion.planner") and getattr(m, name, None) is original:
            monkeypatch.setattr(m, name, value)


def test_the_verdicts_are_the_cells(plans):
    assert plans["go"].go and plans["go"].program is not None
    assert not plans["no-go"].go and plans["no-go"].program is None
    assert to_dict(plans["no-go"])["reasons"]  # it says why


@pytest.mark.parametrize("name", CELLS)
def test_the_verdict_is_unchanged_when_every_reason_is_x(plans, name, monkeypatch):
    from coordmotion.planner.report import reasons

    for fn in WORDING:
        _patch_everywhere(monkeypatch, reasons, fn, lambda *args, **kwargs: "x")
    _patch_everywhere(monkeypatch, reasons, "warnings_for", lambda *args, **kwargs: ["x"])
    again = plan(load_cell(CELLS[name]))  # planned with every sentence "x"
    before = plans[name]
    assert again.go == before.go
    assert (again.causes, again.final_violations, again.repairs, again.binding) == \
        (before.causes, before.final_violations, before.repairs, before.binding)
    report, reference = to_dict(again), to_dict(before)
    assert report["verdict"] == reference["verdict"]
    assert report["reasons"] == ["x"] * len(reference["reasons"])
    assert [r["reason"] for r in report["repairs"]] == ["x"] * len(reference["repairs"])


def _copy_of_the_tree(root: Path) -> Path:
    """The packages, the links of coordmotion/ and pyproject.toml's contracts, under ``root``."""
    skip = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in ("planner", "limits", "benchmarks"):  # every root package of the contracts
        shutil.copytree(ROOT / name, root / name, ignore=skip)
    shutil.copy(ROOT / "cli.py", root / "cli.py")
    shutil.copy(ROOT / "pyproject.toml", root / "pyproject.toml")
    (root / "coordmotion").mkdir()
    shutil.copy(ROOT / "coordmotion" / "__init__.py", root / "coordmotion" / "__init__.py")
    for name in ("planner", "limits", "cli.py"):
        (root / "coordmotion" / name).symlink_to(Path("..") / name)
    return root


def _lint(root: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", "import sys; from importlinter.cli import lint_imports; "
                           "sys.exit(lint_imports(config_filename='pyproject.toml', no_cache=True, no_logo=True))"],
                          cwd=root, capture_output=True, text=True, timeout=120)


def test_a_repair_step_that_imports_the_reasons_breaks_a_contract(tmp_path):
    root = _copy_of_the_tree(tmp_path)
    rigid = root / "planner" / "repair" / "rigid.py"
    text = rigid.read_text(encoding="utf-8")
    anchor = "from __future__ import annotations\n"
    assert anchor in text
    rigid.write_text(text.replace(anchor, anchor + "\nfrom coordmotion.planner.report.reasons import reason_text  # noqa\n"),
                     encoding="utf-8")
    proc = _lint(root)
    out = " ".join(proc.stdout.split())  # the linter wraps long names
    assert proc.returncode != 0, out
    assert "the stages write no words: planner.repair, raw and verify import nothing from planner.report BROKEN" in out
    assert "coordmotion.planner.repair.rigid -> coordmotion.planner.report.reasons" in out
