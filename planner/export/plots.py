"""Figures of a plan for a cell engineer: joints over time (paper Fig. 3), TCP paths (Fig. 4) with
the station's obstacles and the part's footprint, and the station clearance over time.

:func:`figures` returns PNG bytes, it writes nothing (only :mod:`planner.export` writes files).
matplotlib is imported inside the function, with the Agg backend, so that importing this module
(and every command that does not plot) stays fast. The same plan gives byte-identical PNGs: fixed
figure size and dpi, no timestamp or software tag in the PNG metadata.

Long trajectories are decimated per line to at most :data:`MAX_POINTS_PER_LINE` points, keeping
each bucket's minimum and maximum so that a peak (a joint touching its limit) is never lost.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np

from coordmotion.limits.clearance import ClearanceFinding, clearance_findings, part_corners
from coordmotion.limits.models import SOURCE_CELL, SOURCE_NOMINAL
from coordmotion.planner.cell import wrap_words
from coordmotion.planner.frames import base2task

#: Points drawn per line at most: far more than the ~1000 px of a subplot's width, and keeps both
#: figures of a 60 s, 1 ms program well under a second to draw.
MAX_POINTS_PER_LINE = 4000
#: Object-line segments drawn between the two TCPs in xy.png, evenly along the motion (start and end
#: included): evenly in time would crowd them where a robot creeps (Table 2: 12 of 23 s settle).
OBJECT_SEGMENTS = 7
#: Fixed output geometry (inches, dots per inch), part of what makes the bytes repeatable.
JOINTS_FIGSIZE = (12.0, 11.0)
XY_FIGSIZE = (12.0, 8.5)
CLEARANCE_FIGSIZE = (12.0, 6.5)
DPI = 100
#: Obstacles whose footprint lies further than this (mm) from the paths and bases are not drawn
#: in xy.png (named in its footnote instead): one far fence would shrink the motion to a dot.
OBSTACLE_VIEW_MARGIN_MM = 3000.0
#: A flat minimum of a distance wobbles by round-off (~1e-12 mm): its mark goes to the first row
#: within this (mm) of the least value, not to wherever the wobble is lowest.
_FLAT_MINIMUM_MM = 1e-6

_COLOR = {"A": "#1f5fa8", "B": "#c8541c"}
_RAW_COLOR = {"A": "#7fa6d6", "B": "#e6a07d"}
_LIMIT_COLOR = "#b00020"
_OBSTACLE_COLOR = "#6b4f2a"
_PART_COLOR = "#2e7d32"
_PAIR_COLORS = ("#1b1b1b", "#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf",
                "#bcbd22", "#7f7f7f")
_PNG_METADATA = {"Software": None}


def figures(plan) -> dict[str, bytes]:
    """``{"clearance.png": ..., "joints.png": ..., "xy.png": ...}``: PNG bytes of the figures of ``plan``.

    ``plan`` is a :class:`planner.types.Plan`; where ``plan.program`` is None only the raw
    trajectory is drawn, with a no-go note. Joints in deg over t in s; TCPs in mm in task frame ZA;
    distances in mm over t in s.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with plt.rc_context(_STYLE):
        return {
            "joints.png": _render(plt, _joints_figure(plt, plan)),
            "xy.png": _render(plt, _xy_figure(plt, plan)),
            "clearance.png": _render(plt, _clearance_figure(plt, plan)),
        }


_STYLE = {
    "font.size": 9.0,
    "axes.titlesize": 9.5,
    "axes.grid": True,
    "grid.alpha": 0.35,
    "grid.linewidth": 0.6,
    "legend.fontsize": 8.0,
}


def _render(plt, fig) -> bytes:
    try:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=DPI, metadata=_PNG_METADATA)
        return buf.getvalue()
    finally:
        plt.close(fig)


def decimate(values: np.ndarray, max_points: int = MAX_POINTS_PER_LINE) -> np.ndarray:
    """Indices (K,) into ``values`` (N,) to draw, K <= max_points, first and last included.

    Each of max_points // 2 equal buckets contributes the index of its minimum and of its
    maximum, in time order, so extremes survive; at most ``max_points`` indices come back.
    """
    n = values.shape[0]
    if n <= max_points:
        return np.arange(n)
    buckets = max(1, (max_points - 2) // 2)
    edges = np.linspace(0, n, buckets + 1).astype(np.int64)
    width = int(np.max(np.diff(edges)))
    # Pad each bucket to the same width with its own first value, then take argmin/argmax rowwise.
    offsets = edges[:-1, None] + np.arange(width)[None, :]
    valid = offsets < edges[1:, None]
    idx = np.where(valid, offsets, edges[:-1, None])
    block = values[idx]
    lo = idx[np.arange(buckets), np.argmin(block, axis=1)]
    hi = idx[np.arange(buckets), np.argmax(block, axis=1)]
    return np.unique(np.concatenate([[0, n - 1], lo, hi]))


def _source_word(source: str) -> str:
    if source == SOURCE_CELL:
        return "cell file"
    if source == SOURCE_NOMINAL:
        return "nominal"
    return source


def _durations_text(plan) -> str:
    raw = plan.raw.trajectory
    text = f"raw {raw.duration_s:.2f} s"
    if plan.program is not None:
        text += f", final program {plan.program.duration_s:.2f} s"
    return text


def _nogo_note(plan) -> str | None:
    if plan.program is not None:
        return None
    reason = plan.reasons[0] if plan.reasons else "no limit-respecting program was found"
    more = f" (+{len(plan.reasons) - 1} more reasons in report.json)" if len(plan.reasons) > 1 else ""
    return f"NO-GO: no final program, raw trajectory only. {reason}{more}"


def _wrap(text: str, width: int) -> str:
    return "\n".join(wrap_words(text, width))


def base_origins_in_za(cell) -> dict[str, np.ndarray]:
    """Each robot base frame's origin (x, y) in mm in task frame ZA: eqs. (1)-(4) inverted, plus
    b_in_a for B (ZB shares ZA's orientation)."""
    out = {}
    for name in "AB":
        origin = base2task(cell.robots[name].task_in_base, np.zeros(4))[:2]
        out[name] = origin + (np.asarray(cell.b_in_a, dtype=np.float64)[:2] if name == "B" else 0.0)
    return out


def object_rows(tcp_a_xy: np.ndarray, tcp_b_xy: np.ndarray, count: int = OBJECT_SEGMENTS) -> np.ndarray:
    """Row indices (count,) at equal steps of the pair's travelled path (A's plus B's arc length)."""
    step = np.linalg.norm(np.diff(tcp_a_xy, axis=0), axis=1) + np.linalg.norm(np.diff(tcp_b_xy, axis=0), axis=1)
    travelled = np.concatenate([[0.0], np.cumsum(step)])
    if travelled[-1] <= 0.0:
        return np.zeros(1, dtype=np.int64)
    rows = np.searchsorted(travelled, np.linspace(0.0, travelled[-1], count))
    return np.unique(np.clip(rows, 0, travelled.shape[0] - 1))


def _joints_figure(plt, plan):
    """Paper Fig. 3: each robot's four joints over time, raw and final, against their ranges."""
    fig, axes = plt.subplots(4, 2, figsize=JOINTS_FIGSIZE, sharex=True)
    fig.suptitle(f"{plan.cell.name}: joint coordinates over time ({_durations_text(plan)})",
                 fontsize=12, fontweight="bold", y=0.985)
    sources: set = set()
    for col, name in enumerate("AB"):
        for row in range(4):
            sources |= _joint_panel(axes[row, col], plan, name, row)
    ax = axes[0, 0]
    ax.plot([], [], color=_LIMIT_COLOR, lw=1.0, label="joint range limit (shaded: outside)")
    # Above the plots, not over a curve: the motion starts at a corner of each plot.
    fig.legend(*ax.get_legend_handles_labels(), loc="upper center", ncol=3, bbox_to_anchor=(0.5, 0.962),
               frameon=False)
    _joints_foot(fig, plan, sources)
    return fig


def _joint_panel(ax, plan, name: str, row: int) -> set:
    """One joint's panel (robot ``name``, JT``row + 1``): curves, the view zoomed on them with
    the range limits, the range text and labels; returns the sources of the range used."""
    limits = plan.cell.robots[name].limits
    lo, hi = float(limits.position_min[row]), float(limits.position_max[row])
    ymin, ymax, margins = _joint_curves(ax, plan, name, 4 * "AB".index(name) + row, lo, hi)
    _zoom_on_motion(ax, ymin, ymax, lo, hi)
    _range_text(ax, plan, limits, lo, hi, margins)
    ax.set_ylabel(f"JT{row + 1} [deg]")
    if row == 0:
        ax.set_title(f"robot {name} ({plan.cell.robots[name].model.name})", fontweight="bold")
    if row == 3:
        ax.set_xlabel("t [s]")
    return {limits.sources.get("position_min"), limits.sources.get("position_max")}


def _joint_curves(ax, plan, name: str, column: int, lo: float, hi: float) -> tuple[float, float, dict]:
    """Raw (dashed) and final (solid) curves of one joint column (deg over s); returns the
    motion's least and greatest value and each curve's margin to the range [lo, hi] (deg)."""
    prog = plan.program
    raw_color = _RAW_COLOR[name] if prog is not None else _COLOR[name]
    curves = [(plan.raw.trajectory, "raw (generator)", raw_color, "--", 1.1)]
    if prog is not None:
        curves.append((prog, "final program", _COLOR[name], "-", 1.5))
    ymin, ymax = np.inf, -np.inf
    margins = {}
    for traj, label, color, style, width in curves:
        y = traj.joints[:, column]
        keep = decimate(y)
        ax.plot(traj.t[keep], y[keep], style, color=color, lw=width, label=label)
        ymin, ymax = min(ymin, float(y.min())), max(ymax, float(y.max()))
        margins[label.split()[0]] = min(float(y.min()) - lo, hi - float(y.max()))
    return ymin, ymax, margins


def _zoom_on_motion(ax, ymin: float, ymax: float, lo: float, hi: float) -> None:
    """Zoom the y axis on the motion, with headroom for the range text; show a range limit (and
    shade beyond it) only when it is near the motion, as far away the margin text says it."""
    span = max(ymax - ymin, 1.0)
    view_lo, view_hi = ymin - 0.12 * span, ymax + 0.32 * span
    if lo > view_lo - 0.5 * span:
        view_lo = min(view_lo, lo - 0.1 * span)
    if hi < view_hi + 0.5 * span:
        view_hi = max(view_hi, hi + 0.1 * span)
    ax.set_ylim(view_lo, view_hi)
    for bound, far in ((lo, view_lo - 10 * span), (hi, view_hi + 10 * span)):
        if view_lo <= bound <= view_hi:
            ax.axhspan(min(bound, far), max(bound, far), color=_LIMIT_COLOR, alpha=0.12, lw=0)
            ax.axhline(bound, color=_LIMIT_COLOR, lw=1.0)


def _range_text(ax, plan, limits, lo: float, hi: float, margins: dict) -> None:
    """The range, where it came from, and each curve's margin to it (red when outside)."""
    src = _source_word(limits.sources.get("position_min", SOURCE_NOMINAL))
    src_hi = _source_word(limits.sources.get("position_max", SOURCE_NOMINAL))
    words = src if src == src_hi else f"min {src}, max {src_hi}"
    said = {who: f"{'margin' if m >= 0 else 'OUTSIDE by'} {abs(m):.1f} deg" for who, m in margins.items()}
    if plan.program is not None and said["raw"] == said["final"]:
        del said["raw"]
    status = ", ".join(f"{who} {text}" for who, text in reversed(said.items()))
    ax.text(0.01, 0.97, f"range {lo:g} .. {hi:g} deg ({words}): {status}",
            transform=ax.transAxes, va="top", ha="left", fontsize=7.5,
            color=_LIMIT_COLOR if min(margins.values()) < 0 else "#333333",
            bbox={"facecolor": "white", "alpha": 0.8, "lw": 0, "pad": 1.5})


def _joints_foot(fig, plan, sources: set) -> None:
    """The footnote (what the curves are, where the ranges came from), the no-go note, margins."""
    foot = ("Dashed: the generator's raw trajectory; solid: the final, limit-respecting program "
            "(where they coincide, the dashed line lies under the solid one). "
            "The y axis is zoomed on the motion; a limit outside the view is given as its margin.")
    if SOURCE_NOMINAL in sources:
        foot += (" 'nominal': the robot model's default range; no public ZD130S datasheet was found, "
                 "check it against the arm's manual.")
    if SOURCE_CELL in sources:
        foot += " 'cell file': the range set in the cell file."
    fig.text(0.01, 0.005, _wrap(foot, 235), fontsize=7.5, va="bottom", ha="left", color="#333333")
    top = 0.915
    note = _nogo_note(plan)
    if note is not None:
        fig.text(0.5, 0.955, _wrap(note, 150), ha="center", va="top", fontsize=9.5,
                 color=_LIMIT_COLOR, fontweight="bold")
        top = 0.885
    # Fixed margins rather than tight_layout: a third of the drawing time, and the same layout
    # for every plan.
    fig.subplots_adjust(left=0.065, right=0.985, bottom=0.085, top=top - 0.02, hspace=0.12, wspace=0.16)


def _xy_figure(plt, plan):
    """Paper Fig. 4: both TCP paths in the XY plane of ZA, the object, the bases and the station."""
    cell = plan.cell
    fig, ax = plt.subplots(figsize=XY_FIGSIZE)
    fig.suptitle(f"{cell.name}: TCP paths in the XY plane of task frame ZA ({_durations_text(plan)})",
                 fontsize=12, fontweight="bold", y=0.98)
    shown, which = shown_trajectory(plan)
    sa, sb = _xy_paths_of(cell, shown)
    rows = object_rows(sa, sb)
    if cell.part is not None:
        _draw_part(ax, cell, shown, rows)
    far = _draw_obstacles(ax, cell, np.concatenate([sa, sb, list(base_origins_in_za(cell).values())]))
    _draw_object_lines(ax, sa, sb, rows, shown.sample_time)
    _draw_tcp_paths(ax, plan)
    _draw_starts_goals_bases(ax, cell)
    ax.set_aspect("equal", adjustable="datalim")
    ax.margins(0.08)
    ax.set_xlabel("x in ZA [mm]")
    ax.set_ylabel("y in ZA [mm]")
    # Outside the axes: inside, "best" still lands on a path or the bases of some cell.
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), framealpha=0.85, borderaxespad=0.0)
    foot = _xy_foot(cell, shown, which, len(rows), far)
    fig.subplots_adjust(left=0.08, right=0.79, bottom=0.1, top=_foot_and_note(fig, plan, foot))
    return fig


def _xy_paths_of(cell, traj) -> tuple[np.ndarray, np.ndarray]:
    """TCP A and TCP B (N, 2) in mm in ZA (B in ZB + b_in_a)."""
    return traj.tcp[:, 0:2], traj.tcp[:, 4:6] + np.asarray(cell.b_in_a, dtype=np.float64)[:2]


def _draw_object_lines(ax, sa: np.ndarray, sb: np.ndarray, rows: np.ndarray, sample_time: float) -> None:
    """The object, TCP A to TCP B, at ``rows``, each with its time."""
    for k, i in enumerate(rows):
        ax.plot([sa[i, 0], sb[i, 0]], [sa[i, 1], sb[i, 1]], "-", color="#555555", lw=2.2,
                alpha=0.55, solid_capstyle="round", zorder=1,
                label="object (TCP A to TCP B)" if k == 0 else None)
        mid = 0.5 * (sa[i] + sb[i])
        ax.annotate(f"{i * sample_time:.1f} s", mid, fontsize=7, color="#333333",
                    ha="center", va="bottom", xytext=(0, 3), textcoords="offset points")


def _draw_tcp_paths(ax, plan) -> None:
    """Both TCPs' paths, raw dashed and final solid."""
    prog = plan.program
    for traj, label, style, width, palette in (
        (plan.raw.trajectory, "raw", "--", 1.1, _RAW_COLOR if prog is not None else _COLOR),
        (prog, "final", "-", 1.6, _COLOR),
    ):
        if traj is None:
            continue
        for name, xy in zip("AB", _xy_paths_of(plan.cell, traj)):
            keep = np.unique(np.concatenate([decimate(xy[:, 0]), decimate(xy[:, 1])]))
            ax.plot(xy[keep, 0], xy[keep, 1], style, color=palette[name], lw=width, zorder=2,
                    label=f"TCP {name} {label}")


def _draw_starts_goals_bases(ax, cell) -> None:
    b_in_a = np.asarray(cell.b_in_a, dtype=np.float64)
    for name in "AB":
        r = cell.robots[name]
        offset = b_in_a if name == "B" else np.zeros(3)
        start, goal = r.start[:2] + offset[:2], r.goal[:2] + offset[:2]
        ax.plot(*start, "o", ms=8, mfc="white", mec=_COLOR[name], mew=2, zorder=3,
                label=f"{name} start")
        ax.plot(*goal, "*", ms=13, color=_COLOR[name], mec="black", mew=0.5, zorder=3,
                label=f"{name} goal")
    for name, origin in base_origins_in_za(cell).items():
        ax.plot(*origin, "s", ms=11, mfc=_COLOR[name], mec="black", mew=0.8, zorder=3,
                label=f"robot {name} base (JT1 axis)")
        ax.annotate(f"base {name}\n({origin[0]:.0f}, {origin[1]:.0f})", origin, fontsize=8,
                    color=_COLOR[name], ha="center", va="top", xytext=(0, -9), textcoords="offset points")


def _xy_foot(cell, shown, which: str, objects: int, far: list[str]) -> str:
    b_in_a = np.asarray(cell.b_in_a, dtype=np.float64)
    err = float(np.abs(shown.distance_change).max()) if shown.distance_change.size else 0.0
    foot = (f"TCP B drawn in ZA: B in ZB + b_in_a = ({b_in_a[0]:g}, {b_in_a[1]:g}, {b_in_a[2]:g}) mm; "
            "each base from its task frame (eqs. 1-4). Dashed raw paths lie under the final ones where "
            "they coincide. "
            f"Grey: the object at {objects} points evenly along the {which}'s motion, with their times; "
            f"its TCP-TCP distance changes by at most {err:.2f} mm "
            f"(distance_tolerance {cell.distance_tolerance:g} mm).")
    if cell.part is not None:
        foot += (f" Green: the part's footprint from above (its {cell.part.width_mm:g} x {cell.part.height_mm:g} mm "
                 "box between the TCPs, as the clearance check measures it) at the same instants.")
    if cell.obstacles:
        foot += " Brown, hatched: the obstacles' XY footprints (axis-aligned boxes in ZA), with their z range."
    if far:
        foot += f" Not drawn, more than {OBSTACLE_VIEW_MARGIN_MM:g} mm from the motion: {', '.join(far)}."
    return foot


def _foot_and_note(fig, plan, foot: str) -> float:
    """The footnote and, for a no-go, the note under the title of a one-axes figure; returns the
    top of the axes that leaves room for them (figure fraction)."""
    fig.text(0.01, 0.005, _wrap(foot, 190), fontsize=7.5, va="bottom", ha="left", color="#333333")
    note = _nogo_note(plan)
    if note is None:
        return 0.92
    fig.text(0.5, 0.945, _wrap(note, 120), ha="center", va="top", fontsize=9.5, color=_LIMIT_COLOR, fontweight="bold")
    return 0.87


def shown_trajectory(plan):
    """The trajectory xy.png and clearance.png draw, and its name: the final program, or the raw
    trajectory where there is none."""
    if plan.program is not None:
        return plan.program, "final program"
    return plan.raw.trajectory, "raw trajectory"


def part_footprints(cell, traj, rows: np.ndarray) -> list[np.ndarray]:
    """The part's outline seen from above at each of ``rows`` of ``traj``: the convex hull (K, 2)
    in mm in ZA of the 8 corners of the box the clearance check measures."""
    corners = part_corners(cell.station, traj.joints[np.asarray(rows)])
    return [convex_hull_xy(c[:, :2]) for c in corners]


def convex_hull_xy(points: np.ndarray) -> np.ndarray:
    """Convex hull (K, 2) of points (M, 2) in mm, counter-clockwise (Andrew's monotone chain);
    points are taken to the micrometre first, so a box's top and bottom corners, equal in plan
    but for round-off, are one point."""
    pts = sorted({(float(x), float(y)) for x, y in np.round(points, 3)})
    if len(pts) <= 2:
        return np.array(pts)

    def chain(seq):
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0.0:
                out.pop()
            out.append(p)
        return out

    lower, upper = chain(pts), chain(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def _draw_part(ax, cell, traj, rows) -> None:
    from matplotlib.patches import Polygon  # noqa: PLC0415 - matplotlib is loaded by figures()

    for k, outline in enumerate(part_footprints(cell, traj, rows)):
        ax.add_patch(Polygon(outline, closed=True, facecolor=_PART_COLOR, alpha=0.13, edgecolor=_PART_COLOR,
                             lw=1.0, zorder=0.8, label="part footprint" if k == 0 else None))


def _draw_obstacles(ax, cell, motion_xy: np.ndarray) -> list[str]:
    """Draw the obstacles' XY footprints near the motion (mm, ZA); return the names of those too
    far away to draw."""
    from matplotlib.patches import Rectangle  # noqa: PLC0415 - matplotlib is loaded by figures()

    lo, hi = motion_xy.min(axis=0) - OBSTACLE_VIEW_MARGIN_MM, motion_xy.max(axis=0) + OBSTACLE_VIEW_MARGIN_MM
    far, drawn = [], 0
    for ob in cell.obstacles:
        if (ob.max_mm[:2] < lo).any() or (ob.min_mm[:2] > hi).any():
            far.append(ob.name)
            continue
        (x0, y0, z0), (x1, y1, z1) = ob.min_mm, ob.max_mm
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor=_OBSTACLE_COLOR, alpha=0.16, hatch="//",
                               edgecolor=_OBSTACLE_COLOR, lw=1.2, zorder=0.5,
                               label="obstacle (XY footprint)" if drawn == 0 else None))
        # over the footprint's top edge: inside it the part and the paths often run
        ax.annotate(f"{ob.name} (z {z0:g} .. {z1:g})", ((x0 + x1) / 2.0, y1), fontsize=8, color=_OBSTACLE_COLOR,
                    ha="center", va="bottom", fontweight="bold", zorder=4, xytext=(0, 2), textcoords="offset points",
                    bbox={"facecolor": "white", "alpha": 0.7, "lw": 0, "pad": 1.0})
        drawn += 1
    return far


def pair_label(robot: str | None, against: str) -> str:
    """A pair of :attr:`limits.clearance.Station.pairs` as a legend says it: "arm A - pallet"."""
    first = "part" if robot is None else f"arm {robot}"
    second = against.split(":", 1)[1] if against.startswith("obstacle:") else f"arm {against}"
    return f"{first} - {second}"


@dataclass(frozen=True)
class ClearanceSeries:
    """What clearance.png draws: the least distance of each pair over the shown trajectory.

    ``t`` (N,) in s; ``distance_mm`` (N, P) in mm, column p for ``labels[p]`` (the pairs of
    :attr:`limits.clearance.Station.pairs`), min(true distance, ``horizon_mm``) as the check
    measures it; ``findings`` the pairs under ``clearance_mm``; ``which`` names the trajectory.
    """

    which: str
    t: np.ndarray
    labels: tuple[str, ...]
    pairs: tuple[tuple[str | None, str], ...]
    distance_mm: np.ndarray
    clearance_mm: float
    horizon_mm: float
    findings: tuple[ClearanceFinding, ...]

    def plotted(self, p: int) -> tuple[np.ndarray, np.ndarray]:
        """The points drawn for pair ``p``: t (K,) s and distance (K,) mm, decimated keeping
        each bucket's least and greatest distance (the least distance is always drawn)."""
        keep = decimate(self.distance_mm[:, p])
        return self.t[keep], self.distance_mm[keep, p]


def clearance_series(plan) -> ClearanceSeries:
    """The clearance check of the trajectory :func:`shown_trajectory` picks, as series to plot."""
    traj, which = shown_trajectory(plan)
    station = plan.cell.station
    result = clearance_findings(station, traj.joints, traj.sample_time)
    return ClearanceSeries(which, traj.t, tuple(pair_label(*pair) for pair in result.pairs), result.pairs,
                           result.distance_mm, station.clearance_mm, result.horizon_mm, result.findings)


def _clearance_figure(plt, plan):
    cell = plan.cell
    series = clearance_series(plan)
    fig, ax = plt.subplots(figsize=CLEARANCE_FIGSIZE)
    fig.suptitle(f"{cell.name}: least distance between bodies over time, {series.which} "
                 f"({_durations_text(plan)})", fontsize=12, fontweight="bold", y=0.98)
    _plot_pair_distances(ax, series)
    found = _mark_clearance_findings(ax, series)
    if found:  # in the column under the legend: over the plot it would hide the curves it explains
        fig.text(0.775, 0.6, "CLEARANCE VIOLATED\n" + "\n".join(_wrap(line, 42) for line in found), fontsize=8,
                 va="top", ha="left", color=_LIMIT_COLOR, linespacing=1.3)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("least distance [mm]")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), framealpha=0.85, borderaxespad=0.0)
    sources = {cell.robots[n].geometry.source for n in "AB"}
    foot = ("Each curve: the least distance between two bodies, the arms as capsules along their links, the part "
            "and the obstacles as boxes (at or under 0: they touch or overlap). Measured exactly up to the "
            f"clearance + {series.horizon_mm - series.clearance_mm:g} mm = {series.horizon_mm:g} mm; a pair "
            "further apart is drawn at that line. Shaded: under the clearance; v: the first time under it, "
            "x: the least distance. Capsule radii: " + "; ".join(sorted(sources)) + ".")
    if cell.part is None and not cell.obstacles:
        foot += " The cell has no [part] and no [[obstacles]]: only arm A - arm B is checked."
    fig.subplots_adjust(left=0.08, right=0.76, bottom=0.16, top=_foot_and_note(fig, plan, foot))
    return fig


def _plot_pair_distances(ax, series: ClearanceSeries) -> None:
    """One line per pair, the clearance line and the band under it shaded."""
    least = series.distance_mm.min(axis=0) if series.distance_mm.size else np.full(len(series.labels), np.inf)
    for p, label in enumerate(series.labels):
        t, d = series.plotted(p)
        said = f"least {least[p]:.1f} mm" if least[p] < series.horizon_mm else f"beyond {series.horizon_mm:g} mm"
        ax.plot(t, d, "-", color=_PAIR_COLORS[p % len(_PAIR_COLORS)], lw=1.7 if p == 0 else 1.3, zorder=2,
                label=f"{label} ({said})")
    low = min(0.0, float(least.min())) if least.size else 0.0
    span = series.horizon_mm - low
    view_lo, view_hi = low - 0.06 * span, series.horizon_mm + 0.06 * span
    ax.set_ylim(view_lo, view_hi)
    ax.axhspan(view_lo, series.clearance_mm, color=_LIMIT_COLOR, alpha=0.08, lw=0)
    ax.axhline(series.clearance_mm, color=_LIMIT_COLOR, lw=1.2, label=f"clearance {series.clearance_mm:g} mm")
    ax.axhline(series.horizon_mm, color="#777777", lw=0.8, ls=":", label=f"exact up to {series.horizon_mm:g} mm")


def _mark_clearance_findings(ax, series: ClearanceSeries) -> list[str]:
    """Mark each violation where its pair first comes under the clearance and where it is least
    (the start of a flat minimum); return one line of text per violation."""
    lines = []
    for f in series.findings:
        p = series.pairs.index((f.robot, f.against))
        color = _PAIR_COLORS[p % len(_PAIR_COLORS)]
        d = series.distance_mm[:, p]
        first = int(np.argmax(d < series.clearance_mm))
        worst = int(np.argmax(d <= f.peak_mm + _FLAT_MINIMUM_MM))
        ax.plot(series.t[first], d[first], "v", ms=9, color=color, mec="black", mew=0.6, zorder=4)
        ax.plot(series.t[worst], d[worst], "X", ms=10, color=color, mec="black", mew=0.6, zorder=4)
        lines.append(f"{series.labels[p]}: under {series.clearance_mm:g} mm from {f.t_first:.2f} s, "
                     f"least {f.peak_mm:.1f} mm at {series.t[worst]:.2f} s")
    return lines
