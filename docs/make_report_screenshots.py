"""Make the screenshots of report.html in docs/ (headless Chromium, as the browser test drives it).

    python docs/make_report_screenshots.py REPORT.html NAME [T_S]

writes docs/NAME_view.png (the 3D view with its controls and legend, at time T_S, default the
page's opening time) and docs/NAME_charts.png (the first curves), each quantised to a
256-colour palette so the PNGs stay small. docs/html-report.md lists the commands used.
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from tests.planner.export.chromium import Browser  # noqa: E402 - the browser test's driver


def _rect(browser, selector: str) -> dict:
    return browser.evaluate(f"(function(){{var r=document.querySelector('{selector}').getBoundingClientRect();"
                            "return {x: r.left + scrollX, y: r.top + scrollY, width: r.width, height: r.height};})()")


def _save(png: bytes, path: Path) -> None:
    from PIL import Image

    image = Image.open(io.BytesIO(png)).convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT)
    image.save(path, optimize=True)
    print(f"wrote {path} ({path.stat().st_size} bytes)")


def main(report: str, name: str, t_s: str | None = None) -> None:
    with Browser(width=1400, height=1000) as browser:
        browser.open(Path(report).resolve().as_uri())
        browser.wait_for("window.coordmotion && window.coordmotion.ready && window.coordmotion.firstFrameMs !== null")
        if t_s is not None:
            browser.evaluate(f"window.coordmotion.setTime({float(t_s)})")
        _save(browser.screenshot(_rect(browser, "section.viewer")), ROOT / "docs" / f"{name}_view.png")
        charts = _rect(browser, "section.charts")
        charts["height"] = min(charts["height"], 560)
        _save(browser.screenshot(charts), ROOT / "docs" / f"{name}_charts.png")
        if browser.errors:
            raise SystemExit(f"the page reported errors: {browser.errors}")


if __name__ == "__main__":
    main(*sys.argv[1:])
