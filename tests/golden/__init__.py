"""Golden outputs: the sha256 of every bundled cell's program.csv, raw.csv, report.json, A.as and
B.as, committed in hashes.json, so that "the outputs are byte-identical" is something a test says
(tests/test_golden.py), not a note.

Refresh on purpose, after a change that is meant to change an output, with one command from the
repository root:

    python -m tests.golden

It plans every bundled cell as ``cli.py plan`` does and rewrites hashes.json; ``git diff
tests/golden/hashes.json`` then shows which outputs changed.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from tests.helpers import BUNDLED_CELLS, ROOT

#: The outputs whose bytes are pinned (the plots are not: their pixels depend on the font and
#: matplotlib build, not on this project's numbers).
FILES = ("program.csv", "raw.csv", "report.json", "A.as", "B.as")
HASHES = Path(__file__).with_name("hashes.json")


def digest(folder: Path) -> dict[str, str | None]:
    """File name -> sha256 hex of that output of a plan folder (None where the plan wrote none),
    of its bytes with this checkout's own location left out: report.json names the cell by the
    path it was given, and the tests give the bundled cells' absolute paths, which differ from
    one clone to the next (CI plans in a clone of its own)."""
    here = str(ROOT).encode() + b"/"
    return {name: hashlib.sha256((folder / name).read_bytes().replace(here, b"")).hexdigest()
            if (folder / name).exists() else None for name in FILES}


def key(cell: Path) -> str:
    """The name a bundled cell has in hashes.json: its path from the repository root."""
    return cell.resolve().relative_to(ROOT).as_posix()


def cells() -> list[Path]:
    return list(BUNDLED_CELLS)


def load() -> dict:
    return json.loads(HASHES.read_text(encoding="utf-8"))
