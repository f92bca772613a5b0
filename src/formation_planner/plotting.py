"""Figures of a run: the trajectory plot (PNG) and the animation (GIF), in the style of the seed's figures.

Entry points
------------
:func:`plot_trajectories` (:func:`trajectory_figure` builds the figure)
    Arena, obstacles with their inflated margins, paths coloured by time, start and goal formations;
    a legend names every robot (colour, leader) and the symbols.
:func:`animate` (:func:`animation_frames` chooses the frame times)
    Robots (discs with headings and their ids), trails and current plans over time, written as a GIF
    with a legend. The GIF plays in real time (10 frames per second of the run) unless the run is
    longer than ``max_frames`` frames allow; it then plays at a whole-number speed-up (2x, 3x, ...),
    and the speed is printed in its top-right corner either way ("real time" or "2x real time").

Both take plain arrays (times, states, obstacles) so that the simulator and the ROS demo (poses from a
recorded bag) share them. Matplotlib runs with the Agg backend; nothing opens a window.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.artist import Artist
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon, Rectangle
from matplotlib.text import Annotation, Text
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


def _leader_index(v: RunView) -> int | None:
    return list(v.ids).index(v.leader) if v.leader is not None and v.leader in v.ids else None


def robot_labels(v: RunView) -> list[str]:
    """Each robot's label: its id, with ``(leader)`` for the formation leader."""
    li = _leader_index(v)
    return [rid + (" (leader)" if r == li else "") for r, rid in enumerate(v.ids)]


def _legend_handles(v: RunView, extra: Sequence[Artist]) -> list[Artist]:
    """One entry per robot (its colour and id, the leader marked), the obstacle margin, ``extra``."""
    cols = _colors(len(v.ids))
    robots: list[Artist] = [
        Line2D([], [], ls="none", marker="o", ms=8, mfc=cols[r], mec="black", label=label)
        for r, label in enumerate(robot_labels(v))
    ]
    margin = Patch(fill=False, ls="--", ec="0.45", label="obstacle + robot radius")
    return [*robots, margin, *extra]


def _add_legend(fig: Figure, handles: Sequence[Artist], fontsize: float) -> None:
    """The legend below the axes, as many columns as fit (never over the arena)."""
    ncol = min(len(handles), 4)
    fig.legend(handles=handles, loc="outside lower center", ncol=ncol, fontsize=fontsize, frameon=False)


def _label_offset(v: RunView, x: float, y: float) -> tuple[tuple[float, float], str, str]:
    """Offset (points) and alignment of a label at ``(x, y)`` so that it points into the arena."""
    a = v.arena
    right = x > 0.5 * (a.x_min + a.x_max)
    top = y > 0.5 * (a.y_min + a.y_max)
    return (
        (-7.0 if right else 7.0, -7.0 if top else 7.0),
        ("right" if right else "left"),
        ("top" if top else "bottom"),
    )


def _formation_links(ax: plt.Axes, pts: FloatArray, leader_idx: int | None, **kw: object) -> None:
    if leader_idx is None or len(pts) < 2:
        return
    for i in range(len(pts)):
        if i != leader_idx:
            ax.plot([pts[leader_idx, 0], pts[i, 0]], [pts[leader_idx, 1], pts[i, 1]], **kw)  # type: ignore[arg-type]


def draw_run(ax: plt.Axes, v: RunView) -> tuple[LineCollection | None, list[Annotation]]:
    """Draw a run into ``ax``: world, paths coloured by time, start and goal formations; returns the
    last path (for a colour bar) and the robots' labels at their starts."""
    _draw_world(ax, v)
    cols = _colors(len(v.ids))
    t = v.times
    norm = plt.Normalize(float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0)
    lc_last = None
    li = _leader_index(v)
    labels = robot_labels(v)
    texts: list[Annotation] = []
    for r, _rid in enumerate(v.ids):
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
        offset, ha, va = _label_offset(v, float(xy[0, 0]), float(xy[0, 1]))
        ann = ax.annotate(
            labels[r],
            (float(xy[0, 0]), float(xy[0, 1])),
            xytext=offset,
            textcoords="offset points",
            ha=ha,
            va=va,
            fontsize=8,
            color=cols[r],
            annotation_clip=False,
        )
        texts.append(ann)
    _formation_links(ax, v.states[:, 0, :2], li, color="black", lw=0.8, ls=":")
    _formation_links(ax, v.goals, li, color="black", lw=0.8, ls=":")
    return lc_last, texts


def _label_sizes_m(fig: Figure, ax: plt.Axes, texts: Sequence[Text]) -> list[tuple[float, float]]:
    """(width, height) of each text in metres (the axes keep an equal aspect); draws the figure."""
    fig.canvas.draw()
    inv = ax.transData.inverted()
    m_per_px = abs(float(inv.transform((1.0, 0.0))[0] - inv.transform((0.0, 0.0))[0]))
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]  # Agg canvas
    boxes = [t.get_window_extent(renderer) for t in texts]
    return [(b.width * m_per_px, b.height * m_per_px) for b in boxes]


def trajectory_figure(v: RunView) -> Figure:
    """The trajectory figure of ``v`` (the caller closes it: ``plt.close(fig)``)."""
    fig, ax = plt.subplots(figsize=(11, 5.8), dpi=110, layout="constrained")
    lc_last, texts = draw_run(ax, v)
    if lc_last is not None:
        cb = fig.colorbar(lc_last, ax=ax, fraction=0.025, pad=0.01)
        cb.set_label("time [s] (path colour)")
    ax.set_title(v.title, fontsize=10)
    start = Line2D([], [], ls="none", marker="o", ms=8, mfc="0.6", mec="black", label="start (filled)")
    goal = Line2D([], [], ls="none", marker="x", ms=6, color="0.25", label="goal (x in a dashed circle)")
    links = Line2D([], [], color="black", lw=0.8, ls=":", label="leader to followers (start, goal)")
    extra: list[Artist] = [start, goal, links]
    if any(v.dynamic(k) for k in range(len(v.obstacles))):
        extra.append(
            Patch(
                fc=MOVING_COLOUR,
                alpha=0.35,
                ec=MOVING_COLOUR,
                label="moving/appearing obstacle (dashed: first, filled: last)",
            )
        )
    _add_legend(fig, _legend_handles(v, extra), 8.5)
    # the start labels beside their robots, clear of each other and of the arena's edge
    sizes = _label_sizes_m(fig, ax, texts)
    fig.set_layout_engine("none")
    for t, (cx, cy) in zip(texts, place_labels(v.states[:, 0, :2], v.radii, sizes, v.arena), strict=True):
        t.anncoords = "data"
        t.xyann = (cx, cy)
        t.set_horizontalalignment("center")
        t.set_verticalalignment("center")
    return fig


def plot_trajectories(v: RunView, path: str | Path) -> Path:
    """Write the trajectory figure to ``path`` (PNG) and return the path."""
    fig = trajectory_figure(v)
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


def animation_frames(
    t_start: float, t_end: float, fps: int = 10, max_frames: int = 300
) -> tuple[FloatArray, int]:
    """Frame times of an animation of ``[t_start, t_end]`` (s) played at ``fps``, and its speed-up.

    The speed-up is the smallest whole number ``k`` for which the frames, ``k / fps`` s of the run
    apart from ``t_start`` plus a last one at ``t_end``, number at most ``max_frames`` (``k = 1``: real
    time), so the GIF shows exactly ``k`` s of the run per second.
    """
    if fps <= 0 or max_frames < 3:
        raise ValueError(f"fps must be > 0 and max_frames >= 3, got {fps}, {max_frames}")
    span = max(0.0, float(t_end) - float(t_start))

    def frames(k: int) -> FloatArray:
        step = k / fps
        n = math.floor(span / step + 1e-9) + 1
        times = float(t_start) + step * np.arange(n, dtype=float)
        if float(t_start) + span - times[-1] > 1e-6 * max(1.0, step):
            return np.append(times, float(t_start) + span)
        if n > 1:
            times[-1] = float(t_start) + span  # exactly the end
        return times

    speed = max(1, math.ceil(span * fps / (max_frames - 1) - 1e-9))  # ignoring the last frame
    times = frames(speed)
    while len(times) > max_frames:
        speed += 1
        times = frames(speed)
    return np.asarray(times, dtype=float), speed


def place_labels(
    centres: FloatArray, radii: FloatArray, sizes: Sequence[tuple[float, float]], arena: Arena
) -> list[tuple[float, float]]:
    """Centres (m) for the robots' id labels, each beside its robot and clear of the others.

    Greedy, robot by robot: of the positions right, left, above and below the robot's disc, the one
    whose box overlaps the least with the labels already placed, with every disc and with the outside
    of the arena. ``sizes`` are the labels' (width, height) in metres.
    """
    placed: list[tuple[float, float, float, float]] = []  # x0, y0, x1, y1

    def overlap(b: tuple[float, float, float, float], c: tuple[float, float, float, float]) -> float:
        return max(0.0, min(b[2], c[2]) - max(b[0], c[0])) * max(0.0, min(b[3], c[3]) - max(b[1], c[1]))

    discs = [
        (float(x) - float(rr), float(y) - float(rr), float(x) + float(rr), float(y) + float(rr))
        for (x, y), rr in zip(centres, radii, strict=True)
    ]
    out: list[tuple[float, float]] = []
    for r, ((x, y), (w, h)) in enumerate(zip(centres, sizes, strict=True)):
        gap = float(radii[r]) * 1.25
        cands = [
            (x + gap + w / 2, y),
            (x - gap - w / 2, y),
            (x, y + gap + h / 2),
            (x, y - gap - h / 2),
        ]
        best: tuple[float, float] | None = None
        best_cost = math.inf
        for cx, cy in cands:
            box = (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)
            inside = max(0.0, min(box[2], arena.x_max) - max(box[0], arena.x_min)) * max(
                0.0, min(box[3], arena.y_max) - max(box[1], arena.y_min)
            )
            cost = w * h - inside  # outside the arena
            cost += sum(overlap(box, b) for b in placed) + sum(overlap(box, d) for d in discs)
            if cost < best_cost - 1e-12:
                best, best_cost = (float(cx), float(cy)), cost
        assert best is not None
        out.append(best)
        placed.append((best[0] - w / 2, best[1] - h / 2, best[0] + w / 2, best[1] + h / 2))
    return out


def speed_label(speed: int) -> str:
    """The corner label of an animation played at ``speed`` times real time."""
    return "real time" if speed == 1 else f"{speed}x real time"


def animation_figure(
    v: RunView, frame_times: FloatArray, speed: int, dpi: int = 70
) -> tuple[Figure, Callable[[int], list[Artist]]]:
    """The animation's figure and its ``draw(frame)`` function (the caller closes the figure)."""
    t = v.times
    idx = np.clip(np.searchsorted(t, frame_times), 0, len(t) - 1)
    fig, ax = plt.subplots(figsize=(9, 5.0), dpi=dpi, layout="constrained")
    _draw_world(ax, v, animated=True)
    obstacle_patches = _dynamic_patches(ax, v)
    cols = _colors(len(v.ids))
    bodies = [Circle((0.0, 0.0), float(v.radii[r]), fc=cols[r], ec="black") for r in range(len(v.ids))]
    for b in bodies:
        ax.add_patch(b)
    heads = [ax.plot([], [], color="black", lw=1.5)[0] for _ in v.ids]
    trails = [ax.plot([], [], color=cols[r], lw=1.2)[0] for r in range(len(v.ids))]
    plan_lines = [ax.plot([], [], color=cols[r], lw=1.0, ls="--", alpha=0.8)[0] for r in range(len(v.ids))]
    ids = [
        ax.text(0.0, 0.0, rid, fontsize=8, color=cols[r], fontweight="bold", clip_on=True)
        for r, rid in enumerate(v.ids)
    ]
    for r in range(len(v.ids)):
        ax.plot(*v.goals[r], marker="x", color=cols[r], ms=6)
    title = ax.set_title("", fontsize=10)
    ax.text(
        1.0,
        1.015,
        speed_label(speed),
        transform=ax.transAxes,
        ha="right",
        va="bottom",
        fontsize=9,
        bbox={"boxstyle": "round", "fc": "white", "ec": "0.5"},
    )
    goal = Line2D([], [], ls="none", marker="x", ms=6, color="0.25", label="goal")
    trail = Line2D([], [], color="0.3", lw=1.2, label="path so far")
    plan = Line2D([], [], color="0.3", lw=1.0, ls="--", label="current plan")
    _add_legend(fig, _legend_handles(v, [goal, trail, plan]), 8.0)
    moving: list[Artist] = [*obstacle_patches.values(), *bodies, *heads, *trails, *plan_lines, *ids, title]
    for a in moving:
        a.set_animated(True)  # drawn per frame over the static background (blitting)
    sizes = _label_sizes_m(fig, ax, ids)  # lays the figure out once: every frame keeps that layout
    fig.set_layout_engine("none")
    plan_t = np.array([p[0] for p in v.plans]) if v.plans else np.zeros(0)

    def draw(f: int) -> list[Artist]:
        k = int(idx[f])
        for r in range(len(v.ids)):
            x, y, th = v.states[r, k]
            bodies[r].center = (float(x), float(y))
            L = 1.6 * float(v.radii[r])
            heads[r].set_data([x, x + L * np.cos(th)], [y, y + L * np.sin(th)])
            trails[r].set_data(v.states[r, : k + 1, 0], v.states[r, : k + 1, 1])
        for r, (cx, cy) in enumerate(place_labels(v.states[:, k, :2], v.radii, sizes, v.arena)):
            ids[r].set_position((cx, cy))
            ids[r].set_horizontalalignment("center")
            ids[r].set_verticalalignment("center")
        if len(plan_t):
            j = int(np.searchsorted(plan_t, frame_times[f], side="right") - 1)
            if j >= 0:
                P = v.plans[j][1]
                for r in range(min(len(v.ids), P.shape[0])):
                    plan_lines[r].set_data(P[r, :, 0], P[r, :, 1])
        title.set_text(f"{v.title}   t = {frame_times[f] - frame_times[0]:5.1f} s")
        _move_dynamic(obstacle_patches, v, float(frame_times[f]))
        return moving

    return fig, draw


def animate(v: RunView, path: str | Path, fps: int = 10, max_frames: int = 300, dpi: int = 70) -> Path:
    """Write an animated GIF of the run to ``path`` and return the path.

    Real time at ``fps`` frames per second when the run fits in ``max_frames`` frames, else a
    whole-number speed-up (:func:`animation_frames`); the speed is printed in the top-right corner.
    """
    from PIL import Image

    frame_times, speed = animation_frames(float(v.times[0]), float(v.times[-1]), fps, max_frames)
    fig, draw = animation_figure(v, frame_times, speed, dpi)
    canvas = fig.canvas
    background = canvas.copy_from_bbox(fig.bbox)  # type: ignore[attr-defined]  # Agg canvas
    frames: list[Image.Image] = []
    palette: Image.Image | None = None
    try:
        for f in range(len(frame_times)):
            canvas.restore_region(background)  # type: ignore[attr-defined]
            for a in draw(f):
                fig.draw_artist(a)
            w, h = canvas.get_width_height()
            rgba = Image.frombuffer("RGBA", (w, h), bytes(canvas.buffer_rgba()), "raw", "RGBA", 0, 1)  # type: ignore[attr-defined]
            rgb = rgba.convert("RGB")
            if palette is None:  # one palette for every frame, no dithering: small frame deltas
                palette = rgb.quantize(colors=128, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
                frames.append(palette)
            else:
                frames.append(rgb.quantize(palette=palette, dither=Image.Dither.NONE))
    finally:
        plt.close(fig)
    p = Path(path)
    frames[0].save(
        p, save_all=True, append_images=frames[1:], duration=round(1000 / fps), loop=0, optimize=False
    )
    return p
