"""What ``/formation/markers`` shows, as plain data (pure: no ROS import).

:func:`formation_markers` describes the arena, the obstacles, every robot's current plan and its goal
slot as :class:`MarkerSpec` values; :func:`formation_msgs_py.convert.markers_to_msg` turns them into a
``visualization_msgs/MarkerArray`` (the first marker of every array is a ``DELETEALL``, so plans of
robots that no longer have one disappear in RViz and Foxglove).

Namespaces: ``arena`` (LINE_STRIP), ``obstacles`` (LINE_STRIP per obstacle), ``plans`` (LINE_STRIP per
robot, marker id = robot index), ``goals`` (CYLINDER of the robot's radius per robot), ``labels``
(TEXT_VIEW_FACING with the robot id above its goal).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

#: Colours per robot index, RGBA in [0, 1] (matplotlib's tab10, as in the plots).
ROBOT_COLOURS: tuple[tuple[float, float, float, float], ...] = (
    (0.12, 0.47, 0.71, 1.0),
    (1.00, 0.50, 0.05, 1.0),
    (0.17, 0.63, 0.17, 1.0),
    (0.84, 0.15, 0.16, 1.0),
    (0.58, 0.40, 0.74, 1.0),
    (0.55, 0.34, 0.29, 1.0),
    (0.89, 0.47, 0.76, 1.0),
    (0.50, 0.50, 0.50, 1.0),
    (0.74, 0.74, 0.13, 1.0),
    (0.09, 0.75, 0.81, 1.0),
)
OBSTACLE_COLOUR = (0.35, 0.35, 0.35, 1.0)
ARENA_COLOUR = (0.0, 0.0, 0.0, 1.0)
#: Line widths and heights, m.
LINE_WIDTH_M = 0.02
PLAN_WIDTH_M = 0.015
GOAL_HEIGHT_M = 0.01
LABEL_HEIGHT_M = 0.1


@dataclass(frozen=True)
class MarkerSpec:
    """One marker. ``kind`` is ``line_strip``, ``cylinder`` or ``text``; ``points`` (x, y) for lines,
    ``position`` (x, y) for the others; ``scale`` (x, y, z) in metres."""

    ns: str
    marker_id: int
    kind: str
    scale: tuple[float, float, float]
    colour: tuple[float, float, float, float]
    points: tuple[tuple[float, float], ...] = ()
    position: tuple[float, float] = (0.0, 0.0)
    text: str = ""


def robot_colour(index: int) -> tuple[float, float, float, float]:
    return ROBOT_COLOURS[index % len(ROBOT_COLOURS)]


def formation_markers(
    arena: tuple[float, float, float, float],
    obstacles: Sequence[Sequence[Sequence[float]]],
    ids: Sequence[str],
    radii: Sequence[float],
    goals: Mapping[str, Sequence[float]] | None,
    plans: Mapping[str, Sequence[Sequence[float]]] | None,
) -> list[MarkerSpec]:
    """Markers of the arena ``(x_min, x_max, y_min, y_max)``, ``obstacles`` (vertex lists), the goals
    ``{id: (x, y)}`` and the plans ``{id: [(x, y, ...), ...]}`` of robots ``ids`` with ``radii``."""
    x0, x1, y0, y1 = arena
    out = [
        MarkerSpec(
            "arena",
            0,
            "line_strip",
            (LINE_WIDTH_M, 0.0, 0.0),
            ARENA_COLOUR,
            points=((x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)),
        )
    ]
    for k, verts in enumerate(obstacles):
        pts = tuple((float(v[0]), float(v[1])) for v in verts)
        out.append(
            MarkerSpec(
                "obstacles", k, "line_strip", (LINE_WIDTH_M, 0.0, 0.0), OBSTACLE_COLOUR, points=(*pts, pts[0])
            )
        )
    for i, rid in enumerate(ids):
        col = robot_colour(i)
        if plans is not None and rid in plans and len(plans[rid]) >= 2:
            pts = tuple((float(p[0]), float(p[1])) for p in plans[rid])
            out.append(MarkerSpec("plans", i, "line_strip", (PLAN_WIDTH_M, 0.0, 0.0), col, points=pts))
        if goals is not None and rid in goals:
            g = (float(goals[rid][0]), float(goals[rid][1]))
            d = 2.0 * float(radii[i])
            out.append(MarkerSpec("goals", i, "cylinder", (d, d, GOAL_HEIGHT_M), (*col[:3], 0.5), position=g))
            out.append(MarkerSpec("labels", i, "text", (0.0, 0.0, LABEL_HEIGHT_M), col, position=g, text=rid))
    return out
