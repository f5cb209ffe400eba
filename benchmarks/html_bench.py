"""report.html benchmark: the paper cell's page size, its build time, and its load time in a browser.

    python benchmarks/html_bench.py            # JSON on stdout (~30 s on 2 cores)
    python benchmarks/html_bench.py --quick    # smoke run: 2 builds, 2 loads

The plan of cells/paper_table2.toml is made once (not timed). Keys:

- ``html_bytes``: the size of its report.html (UTF-8), goal < 6 MB (6 291 456 B).
- ``html_build_ms``: ``planner.export.html.html_files(plan)`` in this process (poses, body
  distances, curves, the page text), median of 7 after one warm-up.
- ``html_first_frame_ms``: headless Chromium (tests/planner/export/chromium.py: no network, a
  new empty profile, software WebGL) opening the file: the page's ``performance.now()`` when its
  first 3D frame was drawn, i.e. the time from the start of the navigation to the first frame
  (parsing the 1.4 MB file, three.js, the JSON, the scene, the first render), median of 7 loads
  in one browser, each a fresh navigation with the cache disabled. Goal < 2000 ms.
- ``html_browser_start_s``: starting that browser, once (reported apart: not the page's cost).

Every timed key is a median; ``stats`` gives n, min, max and the relative spread
(max - min) / median. The machine is shared: compare medians of one run.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks.run import _stats, machine  # noqa: E402 - the runner's statistics, one home
from coordmotion.planner.cell import load_cell  # noqa: E402
from coordmotion.planner.export.html import html_files  # noqa: E402
from coordmotion.planner.pipeline import plan  # noqa: E402
from tests.planner.export.chromium import Browser  # noqa: E402 - the browser test's driver, one home

PAPER = ROOT / "cells" / "paper_table2.toml"
GOALS = {"html_bytes": ("<=", 6 * 1024 * 1024), "html_first_frame_ms": ("<=", 2000.0)}


def run(quick: bool = False) -> dict:
    repeats = 2 if quick else 7
    p = plan(load_cell(PAPER))
    html_files(p)  # warm-up
    builds = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        page = html_files(p)["report.html"]
        builds.append(1000.0 * (time.perf_counter() - t0))
    with tempfile.TemporaryDirectory(prefix="cm-html-bench-") as tmp:
        path = Path(tmp) / "report.html"
        path.write_text(page, encoding="utf-8")
        t0 = time.perf_counter()
        with Browser() as browser:
            start_s = time.perf_counter() - t0
            browser.call("Network.setCacheDisabled", {"cacheDisabled": True})
            frames = []
            for _ in range(repeats):
                browser.open(path.as_uri())
                frames.append(float(browser.wait_for("window.coordmotion && window.coordmotion.firstFrameMs")))
            errors = list(browser.errors)
    out = {
        "html_bytes": len(page.encode("utf-8")),
        "html_build_ms": _stats(builds)["median"],
        "html_first_frame_ms": _stats(frames)["median"],
        "html_browser_start_s": start_s,
        "page_errors": errors,
        "stats": {"html_build_ms": _stats(builds), "html_first_frame_ms": _stats(frames)},
        "machine": machine(),
    }
    out["goals"] = {k: {"goal": f"{op} {v:g}", "met": out[k] <= v} for k, (op, v) in GOALS.items()}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 builds and 2 loads (a smoke run)")
    print(json.dumps(run(quick=ap.parse_args().quick), indent=2))


if __name__ == "__main__":
    main()
