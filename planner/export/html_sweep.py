"""sweep.html: a sweep's results for reading (docs/html-report.md, docs/sweep.md).

One self-contained page: the summary, the map (map.png inline), the results table sortable by
any column, each point's verdict a link to that point's cell file (shown on the page, with a
download link), and the fastest go point's 3D view and curves (:func:`planner.export.html.viewer`).
Takes plain values (this module sits below planner.sweep), returns text, writes nothing.
"""

from __future__ import annotations

import base64
import html
import math

from coordmotion.planner.export.html import page_foot, page_head, viewer

#: Points whose cell file is put on the page at most (each ~1.5 kB): a sweep of more shows the
#: table for every point and the cells of the first ones only.
MAX_CELL_POINTS = 2000

_STYLE = """
table.results th { cursor: pointer; user-select: none; }
table.results th.sorted-up::after { content: " \\25B2"; } table.results th.sorted-down::after { content: " \\25BC"; }
td.go a { color: #2e7d32; font-weight: bold; } td.no-go a { color: #b00020; } td.error a { color: #8a5a00; }
details.cell:target { outline: 2px solid #1f5fa8; }
img.map { max-width: 100%; border: 1px solid #ccc; }
"""

_SORT_SCRIPT = """
(function () {
  "use strict";
  var table = document.getElementById("sweep-results");
  function key(td) { var v = td.getAttribute("data-v"); var n = parseFloat(v); return v !== "" && isFinite(n) ? n : v; }
  Array.prototype.forEach.call(table.tHead.rows[0].cells, function (th, col) {
    th.addEventListener("click", function () {
      var up = !th.classList.contains("sorted-up");
      Array.prototype.forEach.call(table.tHead.rows[0].cells, function (h) { h.classList.remove("sorted-up", "sorted-down"); });
      th.classList.add(up ? "sorted-up" : "sorted-down");
      var rows = Array.prototype.slice.call(table.tBodies[0].rows);
      rows.sort(function (a, b) {
        var x = key(a.cells[col]), y = key(b.cells[col]);
        if (x === y) return 0;
        if (x === "") return 1;
        if (y === "") return -1;
        var c = (typeof x === typeof y) ? (x < y ? -1 : 1) : (typeof x === "number" ? -1 : 1);
        return up ? c : -c;
      });
      rows.forEach(function (r) { table.tBodies[0].appendChild(r); });
    });
  });
  function openTarget() {
    var target = location.hash && document.getElementById(location.hash.slice(1));
    if (target && target.tagName === "DETAILS") target.open = true;
  }
  window.addEventListener("hashchange", openTarget);
  openTarget();
})();
"""


def sweep_html(title: str, summary: str, columns: list[str], rows: list[list], cells: dict[int, str],
               map_png: bytes | None, best_plan=None, best_point: int | None = None) -> str:
    """The page: ``columns`` and ``rows`` are results.csv's (column "point" first, "verdict"
    among them; None where a value is missing), ``cells`` each point's cell file text,
    ``map_png`` the map's PNG bytes, ``best_plan`` the plan of the fastest go point (or None)."""
    e = html.escape
    verdict_col = columns.index("verdict")
    parts = [page_head(f"sweep {title} - coordmotion", _STYLE),
             f"<header class=\"verdict {'go' if best_plan is not None else 'nogo'}\"><h1>Sweep {e(title)}</h1>"
             f"<p>{e(summary.splitlines()[0]) if summary else ''}</p></header><main class=\"report\">",
             f"<section><h2>Summary</h2><pre>{e(summary)}</pre></section>"]
    if map_png:
        parts.append("<section><h2>Map</h2><img class=\"map\" alt=\"the sweep's map (map.png)\" src=\"data:image/png;base64,"
                     + base64.b64encode(map_png).decode("ascii") + "\"></section>")
    head = "".join(f"<th>{e(c)}</th>" for c in columns)
    body = []
    for row in rows:
        point = int(row[0])
        tds = []
        for k, value in enumerate(row):
            shown = _shown(value)
            if k == verdict_col:
                link = f"<a href=\"#cell-{point}\">{e(shown)}</a>" if point in cells else e(shown)
                tds.append(f"<td class=\"{e(shown)}\" data-v=\"{e(shown)}\">{link}</td>")
            else:
                tds.append(f"<td data-v=\"{e(_sort_value(value))}\">{e(shown)}</td>")
        body.append("<tr>" + "".join(tds) + "</tr>")
    parts.append("<section><h2>Results</h2><p class=\"note\">Click a column's head to sort by it; a verdict "
                 "opens that point's cell file below.</p><table class=\"results\" id=\"sweep-results\">"
                 f"<thead><tr>{head}</tr></thead><tbody>" + "".join(body) + "</tbody></table></section>")
    if best_plan is not None:
        parts.append(f"<section><h2>The fastest go point: {best_point}</h2>"
                     "<p class=\"note\">Its final program in 3D and its curves, as its report.html shows them.</p>"
                     "</section></main>")
        parts.append(viewer(best_plan))
        parts.append("<main class=\"report\">")
    parts.append("<section><h2>Each point's cell</h2>")
    if len(cells) < len(rows):
        parts.append(f"<p class=\"note\">The cells of the first {len(cells)} points of {len(rows)}.</p>")
    for point, text in sorted(cells.items()):
        parts.append(f"<details class=\"cell\" id=\"cell-{point}\"><summary>point {point}</summary>"
                     f"<p><a download=\"point-{point}.toml\" href=\"data:application/toml;charset=utf-8;base64,"
                     f"{base64.b64encode(text.encode('utf-8')).decode('ascii')}\">download point-{point}.toml</a></p>"
                     f"<pre>{e(text)}</pre></details>")
    parts.append(f"</section></main><script>{_SORT_SCRIPT}</script>")
    parts.append(page_foot() if best_plan is not None else "</body></html>\n")
    return "".join(parts)


def _shown(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.6g}" if math.isfinite(value) else ""
    return str(value)


def _sort_value(value) -> str:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return repr(float(value)) if math.isfinite(value) else ""
    return "" if value is None else str(value)
