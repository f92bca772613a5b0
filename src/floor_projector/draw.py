"""A projector frame of the world: what the robots must avoid, the goal slots and the plans, drawn in
floor coordinates through the floor -> projector homography (numpy/OpenCV; no ROS, no display).

:func:`render_floor` draws a :class:`formation_planner.scene.WorldState` on black (black is no light):

1. the arena boundary (thin white);
2. every obstacle (polygons and discs, live and moving ones as their topic places them): filled dim
   red with a bright red edge;
3. the goal slots: a circle of the robot's radius in the robot's colour, and its id written on the
   floor beside it (text is drawn on the floor plane through the homography, so it reads the same
   way whatever the projector's mounting: rotated, mirrored, keystoned);
4. the plans: one line per robot in its colour;
5. a black disc over every robot (``mask_robots``), so the projector never shines on a robot's ArUco
   marker (the overhead tracker must keep seeing it).

Lines map to lines under a homography, so polygons are exact once their vertices are mapped; circles
are drawn as polygons of ``circle_points`` vertices. Widths are in metres on the floor, turned into
pixels with the homography's local scale. A shape with a vertex behind the projector's horizon is
not drawn (counted in :attr:`FloorFrame.skipped`).

Entry points: :func:`render_floor`, :class:`FloorStyle`, :class:`FloorFrame`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from formation_msgs_py.markers import robot_colour
from formation_planner.scene import WorldState

from .homography import FloorHomography

BGR = tuple[int, int, int]
_SHIFT = 4  # fixed-point bits of OpenCV's drawing calls (1/16 px)


@dataclass(frozen=True)
class FloorStyle:
    """Colours (BGR, 0-255) and sizes (m on the floor) of a projector frame."""

    arena_colour: BGR = (160, 160, 160)
    arena_width_m: float = 0.02
    obstacle_fill: BGR = (0, 0, 110)
    obstacle_edge: BGR = (40, 40, 255)
    obstacle_width_m: float = 0.03
    goal_width_m: float = 0.02
    plan_width_m: float = 0.025
    label_height_m: float = 0.08
    mask_robots: bool = True
    #: Masked disc radius as a multiple of the robot's radius.
    mask_scale: float = 1.3
    circle_points: int = 48
    brightness: float = 1.0


@dataclass(frozen=True)
class FloorFrame:
    """One projector frame: ``image`` (H, W, 3) uint8 BGR, shapes ``drawn`` and ``skipped``."""

    image: NDArray[np.uint8]
    drawn: int
    skipped: int


def _bgr(rgba: Sequence[float], brightness: float = 1.0) -> BGR:
    r, g, b = (min(255, round(255 * brightness * float(c))) for c in rgba[:3])
    return (b, g, r)


def _circle(cx: float, cy: float, r: float, n: int) -> NDArray[np.float64]:
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])


class _Canvas:
    def __init__(self, hom: FloorHomography, style: FloorStyle) -> None:
        self.hom = hom
        self.style = style
        self.img = np.zeros((hom.height_px, hom.width_px, 3), dtype=np.uint8)
        self.drawn = 0
        self.skipped = 0

    def _px(self, pts: NDArray[np.float64]) -> NDArray[np.int32] | None:
        uv, ok = self.hom.to_projector(pts)
        if not ok.all() or not np.all(np.abs(uv) < 1e6):
            self.skipped += 1
            return None
        self.drawn += 1
        return np.round(uv * (1 << _SHIFT)).astype(np.int32).reshape(-1, 1, 2)

    def width_px(self, width_m: float, at: NDArray[np.float64]) -> int:
        return max(1, round(width_m * self.hom.px_per_m(at.mean(axis=0))))

    def polygon(self, pts: NDArray[np.float64], fill: BGR | None, edge: BGR | None, width_m: float) -> None:
        px = self._px(pts)
        if px is None:
            return
        if fill is not None:
            cv2.fillPoly(self.img, [px], fill, cv2.LINE_AA, _SHIFT)
        if edge is not None:
            cv2.polylines(self.img, [px], True, edge, self.width_px(width_m, pts), cv2.LINE_AA, _SHIFT)

    def polyline(self, pts: NDArray[np.float64], colour: BGR, width_m: float) -> None:
        px = self._px(pts)
        if px is not None:
            cv2.polylines(self.img, [px], False, colour, self.width_px(width_m, pts), cv2.LINE_AA, _SHIFT)

    def text(self, text: str, x: float, y: float, height_m: float, colour: BGR) -> None:
        """``text`` on the floor, left end at ``(x, y)``, letters ``height_m`` high, reading along +x."""
        font, scale, thick = cv2.FONT_HERSHEY_SIMPLEX, 1.2, 2
        (tw, th), base = cv2.getTextSize(text, font, scale, thick)
        ph = th + base + 4
        patch = np.zeros((ph, tw + 4), dtype=np.uint8)
        cv2.putText(patch, text, (2, th + 2), font, scale, 255, thick, cv2.LINE_AA)
        wm = height_m * (tw + 4) / ph
        floor = np.array([[x, y + height_m], [x + wm, y + height_m], [x + wm, y], [x, y]])
        uv, ok = self.hom.to_projector(floor)
        if not ok.all():
            self.skipped += 1
            return
        x0, y0 = np.floor(uv.min(axis=0)).astype(int) - 1
        x1, y1 = np.ceil(uv.max(axis=0)).astype(int) + 2
        x0, y0 = max(x0, 0), max(y0, 0)
        x1, y1 = min(x1, self.hom.width_px), min(y1, self.hom.height_px)
        if x1 <= x0 or y1 <= y0:  # off the image: nothing to draw
            return
        src = np.array(
            [[-0.5, -0.5], [tw + 3.5, -0.5], [tw + 3.5, ph - 0.5], [-0.5, ph - 0.5]], dtype=np.float32
        )
        m = cv2.getPerspectiveTransform(src, (uv - [x0, y0]).astype(np.float32))
        alpha = (
            cv2.warpPerspective(patch, m, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR).astype(np.float32) / 255
        )
        a = alpha[..., None]
        roi = self.img[y0:y1, x0:x1].astype(np.float32) * (1 - a) + np.array(colour, dtype=np.float32) * a
        self.img[y0:y1, x0:x1] = np.clip(roi + 0.5, 0, 255).astype(np.uint8)
        self.drawn += 1


def render_floor(world: WorldState, hom: FloorHomography, style: FloorStyle | None = None) -> FloorFrame:
    """The projector frame of ``world`` (see the module docstring for what is drawn, in which order)."""
    s = style or FloorStyle()
    c = _Canvas(hom, s)
    if world.arena:
        c.polygon(np.array(world.arena, dtype=float), None, s.arena_colour, s.arena_width_m)
    for o in world.obstacles:
        pts = (
            _circle(*o.centre, o.radius_m, s.circle_points)
            if o.is_disc
            else np.array(o.vertices, dtype=float)
        )
        c.polygon(pts, s.obstacle_fill, s.obstacle_edge, s.obstacle_width_m)
    for g in world.goals:
        col = _bgr(robot_colour(g.index), s.brightness)
        c.polygon(_circle(g.x, g.y, g.radius_m, s.circle_points), None, col, s.goal_width_m)
        c.text(g.robot_id, g.x + 1.2 * g.radius_m, g.y - 0.5 * s.label_height_m, s.label_height_m, col)
    for p in world.plans:
        if len(p.points) >= 2:
            c.polyline(
                np.array(p.points, dtype=float), _bgr(robot_colour(p.index), s.brightness), s.plan_width_m
            )
    if s.mask_robots:
        for r in world.robots:
            c.polygon(_circle(r.x, r.y, s.mask_scale * r.radius_m, s.circle_points), (0, 0, 0), None, 0.0)
    return FloorFrame(c.img, c.drawn, c.skipped)
