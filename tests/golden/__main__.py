"""``python -m tests.golden``: plan every bundled cell and rewrite tests/golden/hashes.json."""

from __future__ import annotations

import contextlib
import io
import json
import tempfile
from pathlib import Path

from coordmotion import cli
from tests.golden import HASHES, cells, digest, key


def main() -> int:
    table = {}
    with tempfile.TemporaryDirectory() as tmp:
        for cell in cells():
            out = Path(tmp) / cell.stem
            with contextlib.redirect_stdout(io.StringIO()):
                status = cli.main(["plan", str(cell), "--out", str(out), "--quiet"])
            table[key(cell)] = {"exit_status": status, "sha256": digest(out)}
            print(f"{key(cell)}: exit {status}")
    HASHES.write_text(json.dumps(table, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    print(f"wrote {HASHES.relative_to(Path.cwd()) if HASHES.is_relative_to(Path.cwd()) else HASHES}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
