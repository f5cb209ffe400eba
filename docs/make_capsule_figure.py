"""Draw docs/zd130s-capsules.png: the ZD130S capsule model over the joint convention, side view.

    python docs/make_capsule_figure.py            # writes docs/zd130s-capsules.png
    python docs/make_capsule_figure.py OUT.png    # or another file

Each panel is the arm plane (r along the arm's azimuth JT1, z up, base frame, mm) at one pair of
JT2, JT3 values: the chain of limits/geometry.py (column, lower arm, upper arm, wrist, flange)
as thin lines, its capsules at the nominal radii as shaded outlines, and the angles JT2 (lower
arm from the vertical) and JT3 (upper arm from the horizontal) marked where they are measured.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Arc, Polygon  # noqa: E402

from coordmotion.limits.geometry import _BODY_POINTS, BODIES, NOMINAL_ZD130S, arm_points_in_plane  # noqa: E402
from coordmotion.limits.models import ZD130S  # noqa: E402

#: (JT2, JT3) in deg for the panels: the zero pose, reaching forward and down, folded up and back.
POSES = ((0.0, 0.0), (45.0, -35.0), (-30.0, 25.0))
COLOURS = {"column": "#7f7f7f", "lower_arm": "#1f77b4", "upper_arm": "#2ca02c", "wrist": "#ff7f0e",
           "flange": "#d62728"}


def stadium(p0, p1, radius: float, count: int = 24) -> np.ndarray:
    """Outline (M, 2) of a 2-D capsule: the segment p0-p1 grown by ``radius``."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    heading = math.atan2(p1[1] - p0[1], p1[0] - p0[0])
    half = np.linspace(-math.pi / 2, math.pi / 2, count)
    cap1 = p1 + radius * np.column_stack([np.cos(heading + half), np.sin(heading + half)])
    cap0 = p0 + radius * np.column_stack([np.cos(heading + math.pi + half), np.sin(heading + math.pi + half)])
    return np.vstack([cap1, cap0])


def draw_pose(ax, jt2: float, jt3: float) -> None:
    links, geometry = ZD130S.links, NOMINAL_ZD130S
    r, z = arm_points_in_plane(links, np.array([0.0, jt2, jt3, 0.0]))
    points = np.column_stack([r, z])
    for name, (i, j) in zip(BODIES, _BODY_POINTS):
        radius = getattr(geometry, name)
        ax.add_patch(Polygon(stadium(points[i], points[j], radius), closed=True, facecolor=COLOURS[name],
                             edgecolor=COLOURS[name], alpha=0.25, lw=1.2))
        ax.plot(*points[[i, j]].T, color=COLOURS[name], lw=2.0)
    ax.plot(*points[[1, 2]].T, color="k", lw=0.8, ls=":")  # the shoulder offset l3, inside the column
    ax.plot(*points.T, "k.", ms=5)
    ax.plot(*points[-1], "kx", ms=9, mew=2)
    ax.annotate("TCP", points[-1], xytext=(8, -14), textcoords="offset points", fontsize=8)
    for label, index in (("S", 2), ("E", 3), ("W", 4), ("F", 5)):
        ax.annotate(label, points[index], xytext=(-14, 6), textcoords="offset points", fontsize=8)
    # JT2: from the vertical through the shoulder; JT3: from the horizontal through the elbow
    shoulder, elbow = points[2], points[3]
    ax.plot([shoulder[0], shoulder[0]], [shoulder[1], shoulder[1] + 600], color="k", lw=0.6, ls="--")
    ax.plot([elbow[0], elbow[0] + 600], [elbow[1], elbow[1]], color="k", lw=0.6, ls="--")
    lo2, hi2 = sorted((90.0, 90.0 - jt2))
    ax.add_patch(Arc(shoulder, 700, 700, theta1=lo2, theta2=hi2, color="k", lw=0.8))
    ax.annotate(f"JT2 = {jt2:g}", shoulder + 380 * np.array([math.sin(math.radians(jt2 / 2)),
                                                             math.cos(math.radians(jt2 / 2))]) + [20, 60],
                fontsize=8)
    lo3, hi3 = sorted((0.0, jt3))
    ax.add_patch(Arc(elbow, 700, 700, theta1=lo3, theta2=hi3, color="k", lw=0.8))
    ax.annotate(f"JT3 = {jt3:g}", elbow + [380, 60 if jt3 >= 0 else -160], fontsize=8)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_title(f"JT2 = {jt2:g} deg, JT3 = {jt3:g} deg", fontsize=9)
    ax.set_aspect("equal")
    ax.set_xlim(-700, 2900)
    ax.set_ylim(-300, 3100)
    ax.set_xlabel("r, along the arm's azimuth JT1 [mm]")
    ax.grid(True, lw=0.3)


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else Path(__file__).resolve().parent / "zd130s-capsules.png"
    fig, axes = plt.subplots(1, len(POSES), figsize=(5.0 * len(POSES), 6.0), sharey=True)
    for ax, (jt2, jt3) in zip(axes, POSES):
        draw_pose(ax, jt2, jt3)
    axes[0].set_ylabel("z, up from the base [mm]")
    handles = [plt.Line2D([], [], color=COLOURS[n], lw=6, alpha=0.4,
                          label=f"{n.replace('_', ' ')}: r = {getattr(NOMINAL_ZD130S, n):g} mm") for n in BODIES]
    fig.legend(handles=handles, loc="lower center", ncol=len(BODIES), fontsize=9, frameon=False,
               bbox_to_anchor=(0.5, 0.0))
    fig.suptitle("ZD130S capsule model over the joint convention, side view of the arm plane "
                 "(radii nominal: no public datasheet gives body sizes)", fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 0.95))
    fig.savefig(out, dpi=110)
    plt.close(fig)
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
