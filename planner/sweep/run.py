"""A whole sweep: validate, prepare the folder, run the missing points, write the final files."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from coordmotion.planner.cell import CellError, parse_cell
from coordmotion.planner.sweep import results as files
from coordmotion.planner.sweep.engines import default_workers, run_dask, run_pool, run_serial
from coordmotion.planner.sweep.grid import point_data, points
from coordmotion.planner.sweep.plot import write_map
from coordmotion.planner.sweep.point import REASON_CLASSES, PointResult
from coordmotion.planner.sweep.progress import Progress
from coordmotion.planner.sweep.spec import Sweep, load_sweep, parse_key_path
from coordmotion.planner.sweep.toml_out import dumps


@dataclass(frozen=True)
class SweepOutcome:
    """What a finished sweep found; its files are in ``out``."""

    out: Path
    counts: dict[str, int]  # verdict -> points
    best: PointResult | None  # the fastest go point; None where no point is go
    summary: str  # the text of summary.txt


def run_sweep(sweep_path: str | Path, out: str | Path, *, workers: int | None = None,
              scheduler: str | None = None, point_timeout: float | None = None,
              plot: str | None = None, progress: bool = True, stream=None) -> SweepOutcome:
    """Check every point of the sweep file with repair and write DIR's files (see docs/sweep.md).

    ``workers``: processes (None: all cores; 0: in this process, one after another).
    ``scheduler``: a Dask scheduler address, or "local" for a LocalCluster of ``workers``.
    ``point_timeout``: s a point may take before it is stopped and made an "error" row.
    ``plot``: "X,Y", the two axis keys map.png shows when the sweep has more than two axes.
    """
    sweep = load_sweep(sweep_path)
    plot_axes = plot_axes_of(sweep, plot)
    if workers is not None and workers < 0:
        raise CellError(f"--workers: expected 0 (in this process) or more worker processes, got {workers}")
    if point_timeout is not None and not (point_timeout > 0 and math.isfinite(point_timeout)):
        raise CellError(f"--point-timeout: expected a positive number of seconds, got {point_timeout:g}")
    if point_timeout is not None and workers == 0 and scheduler is None:
        raise CellError("--point-timeout: needs worker processes to stop a point; expected --workers 1 or more")
    out = Path(out)
    done = files.open_folder(out, sweep)
    grid = points(sweep)
    values = [p.values for p in grid]
    writer = files.ResultsWriter(out, sweep, values, done)
    bar = Progress(len(grid), list(done.values()), stream=stream, enabled=progress)

    def on_result(row: PointResult) -> None:
        writer.add(row)
        bar.add(row)

    todo = [p for p in grid if p.index not in done]
    n = default_workers() if workers is None else workers
    try:
        if scheduler is not None:
            run_dask(todo, on_result, scheduler, max(1, n), point_timeout)
        elif n == 0:
            run_serial(todo, on_result)
        else:
            run_pool(todo, on_result, n, point_timeout)
    finally:
        writer.close()
        bar.close()
    return finish(out, sweep, values, writer.rows(), plot_axes)


def plot_axes_of(sweep: Sweep, plot: str | None) -> tuple[int, ...]:
    """Indices of the axes map.png shows: all of one or two; the named two (or the first two)."""
    if plot is None:
        return tuple(range(min(2, len(sweep.axes))))
    names = [p.strip() for p in plot.split(",")]
    by_path = {a.path: k for k, a in enumerate(sweep.axes)}
    keys = [a.key for a in sweep.axes]
    if len(names) != 2 or names[0] == names[1]:
        raise CellError(f"--plot: expected two different axis keys as X,Y, got {plot!r}")
    out = []
    for name in names:
        try:
            path = parse_key_path(name, "--plot")
        except CellError:
            path = None
        if path not in by_path:
            from coordmotion.planner.cell import _suggest

            raise CellError(f"--plot: {name!r} is not an axis of {sweep.path}" + _suggest(name, keys))
        out.append(by_path[path])
    return tuple(out)


def finish(out: Path, sweep: Sweep, values: list[tuple[float, ...]], rows: list[PointResult],
           plot_axes: tuple[int, ...]) -> SweepOutcome:
    """The final files: a function of the sweep and its rows only, so a resumed run writes the
    same files as an uninterrupted one."""
    complete = len(rows) == sweep.size
    counts = {v: sum(r.verdict == v for r in rows) for v in ("go", "no-go", "error")}
    gos = [r for r in rows if r.verdict == "go" and r.duration_s is not None]
    best = min(gos, key=lambda r: (r.duration_s, r.point)) if gos else None
    files.write_parquet(out, sweep, values, rows)
    write_map(out / files.MAP, sweep, rows, plot_axes)
    if best is not None:
        files.write_atomic(out / files.BEST, best_cell_text(sweep, best, values[best.point]))
    else:
        files.remove_stale(out, files.BEST)
    text = summary_text(sweep, rows, counts, best, values, complete)
    files.write_atomic(out / files.SUMMARY, text)
    return SweepOutcome(out, counts, best, text)


def point_text(sweep: Sweep, values: tuple[float, ...]) -> str:
    return ", ".join(f"{a.key} = {v:g}" for a, v in zip(sweep.axes, values))


def summary_text(sweep: Sweep, rows: list[PointResult], counts: dict, best: PointResult | None,
                 values: list[tuple[float, ...]], complete: bool) -> str:
    lines = [f"sweep {sweep.path} of {sweep.cell_path}: {sweep.size} points"]
    for a in sweep.axes:
        lines.append(f"  {a.key}: {len(a.values)} values from {a.values[0]:g} to {a.values[-1]:g}")
    if not complete:
        lines.append(f"INCOMPLETE: {len(rows)} of {sweep.size} points done; rerun to finish")
    by_class = {c: sum(r.verdict == "no-go" and r.reason_class == c for r in rows) for c in REASON_CLASSES}
    classes = ", ".join(f"{c} {n}" for c, n in by_class.items() if n)
    lines.append(f"go {counts['go']}, no-go {counts['no-go']}" + (f" ({classes})" if classes else "")
                 + f", error {counts['error']}")
    if best is None:
        lines.append("no point is go: see results.csv for the reasons")
    else:
        extra = f", limited by {best.binding}" if best.binding else ""
        if best.worst_use is not None:
            extra += f", worst limit use {100 * best.worst_use:.0f} %"
        lines.append(f"fastest go point: {best.point} ({point_text(sweep, values[best.point])}): "
                     f"{best.duration_s:g} s{extra}")
        lines.append(f"its cell: {files.BEST} (plan it with: coordmotion plan {files.BEST} --out DIR)")
    return "\n".join(lines) + "\n"


def best_cell_text(sweep: Sweep, best: PointResult, point_values: tuple[float, ...]) -> str:
    """The fastest go point's cell as a file of its own: the base cell with the axis values in."""
    base = parse_cell(sweep.cell_data, sweep.cell_path, sweep.cell_name)
    data = dict(point_data(sweep, point_values, base))
    data["name"] = f"{base.name}-point-{best.point}"
    header = (f"The fastest go point of the sweep {Path(sweep.path).name} (point {best.point}, "
              f"{best.duration_s:g} s):\n{point_text(sweep, point_values)}.\n"
              f"The rest is the base cell {Path(sweep.cell_path).name}.")
    return dumps({"name": data.pop("name"), **data}, header)
