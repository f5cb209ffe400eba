"""The README shows the header of A.as for the bundled Table 2 cell: it is what `plan` writes."""

from __future__ import annotations

from tests.helpers import PAPER_CELL, ROOT


def _readme_as_header() -> list[str]:
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("    .PROGRAM paper_"))
    end = next(i for i in range(start, len(lines)) if not lines[i].strip())
    return [line[4:] for line in lines[start:end]]


def test_the_readme_as_header_is_the_one_plan_writes(planned):
    code, out = planned(PAPER_CELL)
    assert code == 0
    shown = _readme_as_header()
    written = (out / "A.as").read_text(encoding="utf-8").splitlines()
    assert len(shown) > 10 and shown[0].startswith(".PROGRAM paper_")
    assert written[:len(shown)] == shown
    assert written[len(shown)].strip().startswith("SIGNAL")  # the header shown whole, up to the code
