"""Figures of a run: the trajectory plot (PNG) and the animation (GIF), in the style of the seed's figures.

Entry points
------------
:func:`plot_trajectories`
    Arena, obstacles with their inflated margins, paths coloured by time, start and goal formations.
:func:`animate`
    Robots (discs with headings), trails and current plans over time, written as a GIF.

Both take plain arrays (times, states, obstacles) so that the simulator and the ROS demo (poses from a
recorded bag) share them. Matplotlib runs with the Agg backend; nothing opens a window.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.artist import Artist
from matplotlib.collections import LineCollection
from matplotlib.patches import Circle, Polygon, Rectangle
from numpy.typing import NDArray

from .geometry import ConvexPolygon
from .scenario import Arena

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class RunView:
    """What the figures show: a run as arrays.

    Attributes
    ----------
    times : ndarray, shape (T,)
    states : ndarray, shape (R, T, 3)
    plans : list of (t, ndarray (R, N+1, 3)), optional
        Plans with the time they were made, for the animation.
    """

    title: str
    ids: Sequence[str]
    radii: FloatArray
    goals: FloatArray
    arena: Arena
    obstacles: Sequence[ConvexPolygon]
    times: FloatArray
    states: FloatArray
    leader: str | None = None
    plans: Sequence[tuple[float, FloatArray]] = ()
    #: Constant velocities of the obstacles (P, 2), m/s; ``obstacles`` are then where they are at
    #: time 0 of ``times`` (None: all static).
    obstacle_velocities: FloatArray | None = None
    #: When each obstacle exists, ``(appears, disappears)`` in s of ``times`` (None: always).
    obstacle_intervals: Sequence[tuple[float, float]] | None = None

    def dynamic(self, k: int) -> bool:
        """Whether obstacle ``k`` moves, appears or disappears during the run."""
        moving = self.obstacle_velocities is not None and bool(np.any(self.obstacle_velocities[k] != 0.0))
        if self.obstacle_intervals is None:
            return moving
        a, b = self.obstacle_intervals[k]
        return moving or a > float(self.times[0]) or b < float(self.times[-1])

    def obstacle_at(self, k: int, t: float) -> ConvexPolygon | None:
        """Obstacle ``k`` where it is at ``t`` (s), or None when it does not exist then."""
        if self.obstacle_intervals is not None:
            a, b = self.obstacle_intervals[k]
            if not a <= t < b:
                return None
        o = self.obstacles[k]
        if self.obstacle_velocities is None or not np.any(self.obstacle_velocities[k] != 0.0):
            return o
        return o.translated(t * self.obstacle_velocities[k])

    def obstacle_span(self, k: int) -> tuple[float, float]:
        """First and last time of the run at which obstacle ``k`` exists and overlaps the arena (s;
        ``t1 < t0`` when it never does)."""
        t0, t1 = float(self.times[0]), float(self.times[-1])
        if self.obstacle_intervals is not None:
            appears, gone = self.obstacle_intervals[k]
            t0, t1 = max(t0, appears), min(t1, gone - 1e-6)
        if t1 < t0:
            return t0, t1
        a = self.arena
        ts = np.linspace(t0, t1, 400)
        seen = []
        for t in ts:
            o = self.obstacle_at(k, float(t))
            if o is None:
                continue
            lo, hi = o.vertices.min(axis=0), o.vertices.max(axis=0)
            if lo[0] <= a.x_max and hi[0] >= a.x_min and lo[1] <= a.y_max and hi[1] >= a.y_min:
                seen.append(float(t))
        return (seen[0], seen[-1]) if seen else (t1, t0)


def _colors(n: int) -> list[tuple[float, float, float, float]]:
    cmap = plt.get_cmap("tab10")
    return [cmap(i % 10) for i in range(n)]


#: Colour of the obstacles that move or appear (their path, start and end positions).
MOVING_COLOUR = "tab:red"


def _draw_dynamic_obstacle(ax: plt.Axes, v: RunView, k: int, animated: bool) -> None:
    """A moving or appearing obstacle: its path (centroid, with an arrow), and (``animated`` False) its
    start position (outline) and end position (filled), labelled with the times."""
    t0, t1 = v.obstacle_span(k)
    if t1 < t0:
        return
    first, last = v.obstacle_at(k, t0), v.obstacle_at(k, t1)
    assert first is not None and last is not None
    c0, c1 = first.vertices.mean(axis=0), last.vertices.mean(axis=0)
    if float(np.hypot(*(c1 - c0))) > 1e-6:
        ax.plot([c0[0], c1[0]], [c0[1], c1[1]], color=MOVING_COLOUR, lw=1.0, ls=":", alpha=0.8)
        ax.annotate(
            "",
            xy=(float(c1[0]), float(c1[1])),
            xytext=(float(0.5 * (c0[0] + c1[0])), float(0.5 * (c0[1] + c1[1]))),
            arrowprops={"arrowstyle": "->", "color": MOVING_COLOUR, "lw": 1.0},
        )
    if animated:
        return
    ax.add_patch(Polygon(first.vertices, closed=True, fill=False, ec=MOVING_COLOUR, lw=1.0, ls="--"))
    ax.add_patch(Polygon(last.vertices, closed=True, fc=MOVING_COLOUR, ec="0.2", lw=1.0, alpha=0.35))
    ax.text(c0[0], c0[1], f"O{k} t={t0:.0f}s", ha="center", va="center", fontsize=7, color=MOVING_COLOUR)
    if float(np.hypot(*(c1 - c0))) > 1e-6:
        ax.text(c1[0], c1[1], f"O{k} t={t1:.0f}s", ha="center", va="center", fontsize=7, color="0.1")


def _dynamic_patches(ax: plt.Axes, v: RunView) -> dict[int, Polygon]:
    """One patch per moving or appearing obstacle, for the animation (:func:`_move_dynamic`)."""
    out = {}
    for k in range(len(v.obstacles)):
        if v.dynamic(k):
            p = Polygon(v.obstacles[k].vertices, closed=True, fc=MOVING_COLOUR, ec="0.2", lw=1.0, alpha=0.6)
            ax.add_patch(p)
            out[k] = p
    return out


def _move_dynamic(patches: dict[int, Polygon], v: RunView, t: float) -> list[Artist]:
    """Put each animated obstacle where it is at ``t`` (hidden when it does not exist then)."""
    for k, p in patches.items():
        o = v.obstacle_at(k, t)
        p.set_visible(o is not None)
        if o is not None:
            p.set_xy(o.vertices)
    return list(patches.values())


def _draw_world(ax: plt.Axes, v: RunView, animated: bool = False) -> None:
    a = v.arena
    ax.add_patch(Rectangle((a.x_min, a.y_min), a.width, a.height, fill=False, lw=1.5, ec="black"))
    margin = float(np.max(v.radii)) if len(v.radii) else 0.0
    for k, o in enumerate(v.obstacles):
        if v.dynamic(k):
            _draw_dynamic_obstacle(ax, v, k, animated)
            continue
        if margin > 0:
            infl = o.inflated(margin)
            ax.add_patch(Polygon(infl.vertices, closed=True, fill=False, ls="--", lw=1.0, ec="0.45"))
        ax.add_patch(Polygon(o.vertices, closed=True, fc="0.55", ec="0.2", lw=1.0, alpha=0.9))
        c = o.vertices.mean(axis=0)
        ax.text(c[0], c[1], f"O{k}", ha="center", va="center", fontsize=8, color="white")
    ax.set_xlim(a.x_min - 0.1, a.x_max + 0.1)
    ax.set_ylim(a.y_min - 0.1, a.y_max + 0.1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _formation_links(ax: plt.Axes, pts: FloatArray, leader_idx: int | None, **kw: object) -> None:
    if leader_idx is None or len(pts) < 2:
        return
    for i in range(len(pts)):
        if i != leader_idx:
            ax.plot([pts[leader_idx, 0], pts[i, 0]], [pts[leader_idx, 1], pts[i, 1]], **kw)  # type: ignore[arg-type]


def draw_run(ax: plt.Axes, v: RunView) -> LineCollection | None:
    """Draw a run into ``ax``: world, paths coloured by time, start and goal formations."""
    _draw_world(ax, v)
    cols = _colors(len(v.ids))
    t = v.times
    norm = plt.Normalize(float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0)
    lc_last = None
    li = list(v.ids).index(v.leader) if v.leader is not None and v.leader in v.ids else None
    for r, rid in enumerate(v.ids):
        xy = v.states[r, :, :2]
        seg = np.stack([xy[:-1], xy[1:]], axis=1)
        lc = LineCollection(list(seg), cmap="viridis", norm=norm, lw=2.2)
        lc.set_array(0.5 * (t[:-1] + t[1:]))
        ax.add_collection(lc)
        lc_last = lc
        ax.plot(xy[:, 0], xy[:, 1], color=cols[r], lw=0.6, alpha=0.6)
        ax.add_patch(
            Circle((float(xy[0, 0]), float(xy[0, 1])), float(v.radii[r]), fc=cols[r], ec="black", alpha=0.8)
        )
        g = (float(v.goals[r][0]), float(v.goals[r][1]))
        ax.add_patch(Circle(g, float(v.radii[r]), fill=False, ec=cols[r], lw=1.5, ls="--"))
        ax.plot(*g, marker="x", color=cols[r], ms=6)
        ax.annotate(
            rid + (" (leader)" if r == li else ""),
            (float(xy[0, 0]), float(xy[0, 1])),
            xytext=(6, 6),
            textcoords="offset points",
            fontsize=8,
            color=cols[r],
        )
    _formation_links(ax, v.states[:, 0, :2], li, color="black", lw=0.8, ls=":")
    _formation_links(ax, v.goals, li, color="black", lw=0.8, ls=":")
    return lc_last


def plot_trajectories(v: RunView, path: str | Path) -> Path:
    """Write the trajectory figure to ``path`` (PNG) and return the path."""
    fig, ax = plt.subplots(figsize=(11, 5.2), dpi=110)
    lc_last = draw_run(ax, v)
    if lc_last is not None:
        cb = fig.colorbar(lc_last, ax=ax, fraction=0.025, pad=0.01)
        cb.set_label("time [s]")
    moving = (
        "; red: moving/appearing obstacle, dashed: first, filled: last"
        if any(v.dynamic(k) for k in range(len(v.obstacles)))
        else ""
    )
    ax.set_title(
        v.title + f"   (filled: start, dashed: goal, dashed outline: obstacle + robot radius{moving})",
        fontsize=9,
    )
    fig.tight_layout()
    p = Path(path)
    fig.savefig(p)
    plt.close(fig)
    return p


def plot_panels(views: Sequence[RunView], path: str | Path, ncols: int = 2) -> Path:
    """Several runs side by side (e.g. a weight study), each with its own title; PNG at ``path``."""
    n = len(views)
    nrows = (n + ncols - 1) // ncols
    fig, axes = plt.subplots(nrows, ncols, figsize=(7.5 * ncols, 3.6 * nrows), dpi=100, squeeze=False)
    for ax, v in zip(axes.ravel(), views, strict=False):
        draw_run(ax, v)
        ax.set_title(v.title, fontsize=9)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    fig.tight_layout()
    p = Path(path)
    fig.savefig(p)
    plt.close(fig)
    return p


def animate(v: RunView, path: str | Path, fps: int = 10, max_frames: int = 150, dpi: int = 70) -> Path:
    """Write an animated GIF of the run to ``path`` and return the path."""
    t = v.times
    n = max(2, min(max_frames, int((t[-1] - t[0]) * fps) + 1))
    frame_times = np.linspace(float(t[0]), float(t[-1]), n)
    idx = np.clip(np.searchsorted(t, frame_times), 0, len(t) - 1)
    fig, ax = plt.subplots(figsize=(9, 4.3), dpi=dpi)
    _draw_world(ax, v, animated=True)
    obstacle_patches = _dynamic_patches(ax, v)
    cols = _colors(len(v.ids))
    bodies = [Circle((0.0, 0.0), float(v.radii[r]), fc=cols[r], ec="black") for r in range(len(v.ids))]
    for b in bodies:
        ax.add_patch(b)
    heads = [ax.plot([], [], color="black", lw=1.5)[0] for _ in v.ids]
    trails = [ax.plot([], [], color=cols[r], lw=1.2)[0] for r in range(len(v.ids))]
    plan_lines = [ax.plot([], [], color=cols[r], lw=1.0, ls="--", alpha=0.8)[0] for r in range(len(v.ids))]
    for r in range(len(v.ids)):
        ax.plot(*v.goals[r], marker="x", color=cols[r], ms=6)
    title = ax.set_title("")
    plan_t = np.array([p[0] for p in v.plans]) if v.plans else np.zeros(0)

    def draw(f: int) -> list[Artist]:
        k = int(idx[f])
        for r in range(len(v.ids)):
            x, y, th = v.states[r, k]
            bodies[r].center = (float(x), float(y))
            L = 1.6 * float(v.radii[r])
            heads[r].set_data([x, x + L * np.cos(th)], [y, y + L * np.sin(th)])
            trails[r].set_data(v.states[r, : k + 1, 0], v.states[r, : k + 1, 1])
        if len(plan_t):
            j = int(np.searchsorted(plan_t, frame_times[f], side="right") - 1)
            if j >= 0:
                P = v.plans[j][1]
                for r in range(min(len(v.ids), P.shape[0])):
                    plan_lines[r].set_data(P[r, :, 0], P[r, :, 1])
        title.set_text(f"{v.title}   t = {frame_times[f]:5.1f} s")
        obstacles = _move_dynamic(obstacle_patches, v, float(frame_times[f]))
        return [*obstacles, *bodies, *heads, *trails, *plan_lines, title]

    anim = FuncAnimation(fig, draw, frames=n, interval=1000 / fps, blit=False)
    p = Path(path)
    anim.save(str(p), writer=PillowWriter(fps=fps))
    plt.close(fig)
    return p
