"""What the stack's topics say about the world, as plain data, and the scene a viewer draws of it
(pure: no ROS, no Foxglove, no OpenCV import).

The live web view (:mod:`formation_planner.webview`, ``formation-webview``) and the floor projector
(:mod:`floor_projector`, ``formation-projector``) consume the same topics and draw the same things; this
module is what they share:

* :func:`marker_actions_from_msg` reads a ``visualization_msgs/MarkerArray`` (an rclpy message or a
  ``rosbags`` object: attributes only) into :class:`MarkerAction` values, with each marker's pose
  applied to its points;
* :class:`MarkerStore` applies them in order (ADD / DELETE / DELETEALL per namespace and id, lifetimes);
* :class:`WorldModel` keeps the latest markers of every marker topic, every robot's pose and plan and
  the planner's status, and :meth:`WorldModel.snapshot` gives a :class:`WorldState`: the arena, the
  obstacles (polygons and discs, live and moving ones included as their topic moves them), the goal
  slots, the plans, the robots and the status, in floor coordinates (``world`` frame, m);
* :func:`scene_entities` turns a :class:`WorldState` into :class:`Entity` values (lines, cylinders,
  arrows, texts; the shapes of Foxglove's ``SceneEntity``), and :func:`entity_deletions` lists the
  entities of the previous update that are gone.

How markers are read: on a *marker topic* (``/formation/markers``, the planner's) the namespace says
what a marker is (``arena``, ``obstacles`` or any namespace containing ``obstacle``, ``goals`` with
``labels``; ``plans`` are ignored, since every robot's plan comes from ``/<id>/plan``); on an *obstacle
topic* (a topic of obstacles on standard interfaces, e.g. one LINE_STRIP polygon per obstacle, ``ns``
and ``id`` naming it) every LINE_STRIP, CYLINDER, SPHERE and CUBE marker is an obstacle. Markers in
other frames than ``world`` and of other types are counted (``WorldState.ignored``), never drawn.

Entry points: :func:`marker_actions_from_msg`, :class:`MarkerStore`, :class:`WorldModel`,
:class:`WorldState`, :func:`scene_entities`, :func:`entity_deletions`, :class:`SceneStyle`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from formation_msgs_py.markers import ARENA_COLOUR, OBSTACLE_COLOUR, robot_colour
from formation_msgs_py.names import WORLD_FRAME

Colour = tuple[float, float, float, float]
XY = tuple[float, float]
XYZ = tuple[float, float, float]

# visualization_msgs/Marker type and action constants (the message's own values).
_ARROW, _CUBE, _SPHERE, _CYLINDER, _LINE_STRIP, _LINE_LIST = 0, 1, 2, 3, 4, 5
_TEXT_VIEW_FACING = 9
_KINDS = {
    _ARROW: "arrow",
    _CUBE: "cube",
    _SPHERE: "sphere",
    _CYLINDER: "cylinder",
    _LINE_STRIP: "line_strip",
    _LINE_LIST: "line_list",
    _TEXT_VIEW_FACING: "text",
}
ADD, DELETE, DELETEALL = "add", "delete", "deleteall"
_ACTIONS = {0: ADD, 1: ADD, 2: DELETE, 3: DELETEALL}  # 1 was MODIFY (deprecated: same as ADD)


@dataclass(frozen=True)
class MarkerAction:
    """One ``visualization_msgs/Marker`` as plain data, in the ``world`` frame.

    ``points`` are the marker's points with its pose applied (x, y, m); ``position`` and ``yaw_rad``
    are the marker's pose; ``scale`` (x, y, z) in metres; ``kind`` is ``line_strip``, ``line_list``,
    ``cylinder``, ``sphere``, ``cube``, ``arrow``, ``text`` or ``other:<type>``; ``lifetime_s`` 0 means
    until deleted; ``frame_id`` is the header's frame (markers in other frames are not drawn).
    """

    action: str
    ns: str
    marker_id: int
    kind: str = "line_strip"
    points: tuple[XY, ...] = ()
    position: XYZ = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    scale: XYZ = (0.0, 0.0, 0.0)
    colour: Colour = (1.0, 1.0, 1.0, 1.0)
    text: str = ""
    lifetime_s: float = 0.0
    frame_id: str = WORLD_FRAME


def _yaw(q: Any) -> float:
    x, y, z, w = float(q.x), float(q.y), float(q.z), float(q.w)
    if x * x + y * y + z * z + w * w < 1e-12:
        return 0.0
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def marker_actions_from_msg(msg: Any) -> list[MarkerAction]:
    """The markers of a ``visualization_msgs/MarkerArray`` (or a single ``Marker``), in order.

    Reads attributes only (rclpy messages and ``rosbags`` objects alike). Points are transformed by
    the marker's pose (x, y and yaw: the floor is flat); non-finite values drop the marker.
    """
    markers = getattr(msg, "markers", None)
    if markers is None:
        markers = [msg]
    out: list[MarkerAction] = []
    for m in markers:
        action = _ACTIONS.get(int(m.action))
        if action is None:
            continue
        frame = str(m.header.frame_id)
        if action != ADD:
            out.append(MarkerAction(action, str(m.ns), int(m.id), frame_id=frame))
            continue
        p = m.pose.position
        yaw = _yaw(m.pose.orientation)
        c, s = math.cos(yaw), math.sin(yaw)
        px, py, pz = float(p.x), float(p.y), float(p.z)
        pts = tuple(
            (px + c * float(q.x) - s * float(q.y), py + s * float(q.x) + c * float(q.y)) for q in m.points
        )
        vals = [px, py, pz, yaw, *(v for xy in pts for v in xy)]
        if not all(math.isfinite(v) for v in vals):
            continue
        typ = int(m.type)
        lifetime = m.lifetime
        out.append(
            MarkerAction(
                ADD,
                str(m.ns),
                int(m.id),
                _KINDS.get(typ, f"other:{typ}"),
                pts,
                (px, py, pz),
                yaw,
                (float(m.scale.x), float(m.scale.y), float(m.scale.z)),
                (float(m.color.r), float(m.color.g), float(m.color.b), float(m.color.a)),
                str(m.text),
                int(lifetime.sec) + int(lifetime.nanosec) * 1e-9,
                frame,
            )
        )
    return out


class MarkerStore:
    """The markers in force on one topic: ADD replaces ``(ns, id)``, DELETE removes it, DELETEALL
    removes every marker (of every namespace, as RViz does); a marker with a lifetime expires."""

    def __init__(self) -> None:
        self._markers: dict[tuple[str, int], tuple[MarkerAction, float]] = {}

    def apply(self, actions: Iterable[MarkerAction], now_s: float) -> None:
        """Apply ``actions`` in order, received at ``now_s`` (s)."""
        for a in actions:
            if a.action == DELETEALL:
                self._markers.clear()
            elif a.action == DELETE:
                self._markers.pop((a.ns, a.marker_id), None)
            else:
                expires = now_s + a.lifetime_s if a.lifetime_s > 0 else math.inf
                self._markers[(a.ns, a.marker_id)] = (a, expires)

    def active(self, now_s: float) -> list[MarkerAction]:
        """Markers in force at ``now_s``, by namespace and id (expired ones are dropped)."""
        for k in [k for k, (_, exp) in self._markers.items() if exp < now_s]:
            del self._markers[k]
        return [a for _, (a, _) in sorted(self._markers.items())]


@dataclass(frozen=True)
class Obstacle:
    """An obstacle on the floor: a polygon (``vertices``, m, not closed) or a disc (``centre``,
    ``radius_m``); ``source`` names it (``topic:ns/id``)."""

    source: str
    vertices: tuple[XY, ...] = ()
    centre: XY = (0.0, 0.0)
    radius_m: float = 0.0

    @property
    def is_disc(self) -> bool:
        return not self.vertices


@dataclass(frozen=True)
class RobotView:
    """One robot: latest pose (``x, y`` m, ``theta`` rad, ``stamp_s``), its age and whether it is stale.
    ``index`` orders the colours (the planner's robot order)."""

    robot_id: str
    index: int
    x: float
    y: float
    theta: float
    stamp_s: float
    age_s: float
    stale: bool
    radius_m: float


@dataclass(frozen=True)
class GoalSlot:
    robot_id: str
    index: int
    x: float
    y: float
    radius_m: float


@dataclass(frozen=True)
class PlanView:
    robot_id: str
    index: int
    points: tuple[XY, ...]
    stamp_s: float


@dataclass(frozen=True)
class WorldState:
    """Everything a viewer draws at one instant (floor coordinates, ``world`` frame, m).

    Attributes
    ----------
    stamp_s : float
        When the snapshot was taken, s (ROS time of the viewer).
    arena : tuple of (x, y)
        The arena boundary (closed polygon, not repeated), or empty when no arena marker arrived.
    obstacles : tuple of Obstacle
    goals, plans, robots : tuples
        Goal slots, plans and robots, robot by robot.
    status : mapping or None
        The last ``/formation/status`` object; ``status_age_s`` its age (inf when none came).
    extra : tuple of MarkerAction
        Markers of a marker topic in namespaces this module does not interpret (drawn as they are by
        the web view, ignored by the projector).
    ignored : int
        Markers in force that are not drawn (another frame, or a type not drawn).
    """

    stamp_s: float
    arena: tuple[XY, ...] = ()
    obstacles: tuple[Obstacle, ...] = ()
    goals: tuple[GoalSlot, ...] = ()
    plans: tuple[PlanView, ...] = ()
    robots: tuple[RobotView, ...] = ()
    status: Mapping[str, Any] | None = None
    status_age_s: float = math.inf
    extra: tuple[MarkerAction, ...] = ()
    ignored: int = 0


#: Marker kinds that are obstacles on an obstacle topic (and in an ``*obstacle*`` namespace).
_OBSTACLE_KINDS = ("line_strip", "cylinder", "sphere", "cube")


def _obstacle_of(source: str, a: MarkerAction) -> Obstacle | None:
    if a.kind == "line_strip":
        pts = list(a.points)
        if len(pts) >= 2 and math.dist(pts[0], pts[-1]) < 1e-9:
            pts = pts[:-1]
        return Obstacle(source, vertices=tuple(pts)) if len(pts) >= 3 else None
    if a.kind in ("cylinder", "sphere"):
        return Obstacle(
            source, centre=(a.position[0], a.position[1]), radius_m=0.5 * max(a.scale[0], a.scale[1])
        )
    if a.kind == "cube":
        hx, hy = 0.5 * a.scale[0], 0.5 * a.scale[1]
        c, s = math.cos(a.yaw_rad), math.sin(a.yaw_rad)
        x, y = a.position[0], a.position[1]
        corners = ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))
        return Obstacle(source, vertices=tuple((x + c * u - s * v, y + s * u + c * v) for u, v in corners))
    return None


class WorldModel:
    """The latest of every input of a viewer; :meth:`snapshot` assembles a :class:`WorldState`.

    Parameters
    ----------
    robots : sequence of str
        Robot ids known from the start (their colour order); more are added by :meth:`add_robot`
        (e.g. from the ``robots`` list of ``/formation/status``).
    pose_timeout_s : float
        A robot whose newest pose is older than this is drawn as stale, s.
    robot_radius_m : float
        Radius of a robot until a goal slot says otherwise (the planner's goal cylinder has the
        robot's diameter), m.
    """

    def __init__(
        self, robots: Sequence[str] = (), pose_timeout_s: float = 1.0, robot_radius_m: float = 0.1
    ) -> None:
        self.pose_timeout_s = float(pose_timeout_s)
        self.robot_radius_m = float(robot_radius_m)
        self._robots: list[str] = []
        self._stores: dict[str, tuple[MarkerStore, bool]] = {}
        self._poses: dict[str, tuple[float, float, float, float]] = {}
        self._plans: dict[str, tuple[tuple[XY, ...], float]] = {}
        self._status: tuple[Mapping[str, Any], float] | None = None
        for r in robots:
            self.add_robot(r)

    @property
    def robots(self) -> tuple[str, ...]:
        return tuple(self._robots)

    def add_robot(self, robot_id: str) -> bool:
        """Know robot ``robot_id`` (True when it is new)."""
        if robot_id in self._robots:
            return False
        self._robots.append(robot_id)
        return True

    def add_marker_topic(self, topic: str, obstacles_only: bool = False) -> None:
        """Keep the markers of ``topic``; ``obstacles_only``: every shape on it is an obstacle."""
        self._stores.setdefault(topic, (MarkerStore(), obstacles_only))

    def on_markers(self, topic: str, actions: Iterable[MarkerAction], now_s: float) -> None:
        self.add_marker_topic(topic)
        self._stores[topic][0].apply(actions, now_s)

    def on_pose(self, robot_id: str, x: float, y: float, theta: float, stamp_s: float) -> None:
        self.add_robot(robot_id)
        self._poses[robot_id] = (float(x), float(y), float(theta), float(stamp_s))

    def on_plan(self, robot_id: str, points: Sequence[Sequence[float]], stamp_s: float) -> None:
        """A robot's plan: its (x, y) points (an empty plan removes it)."""
        self.add_robot(robot_id)
        pts = tuple((float(p[0]), float(p[1])) for p in points)
        if pts:
            self._plans[robot_id] = (pts, float(stamp_s))
        else:
            self._plans.pop(robot_id, None)

    def on_status(self, status: Mapping[str, Any], now_s: float) -> list[str]:
        """A ``/formation/status`` object received at ``now_s``; returns the robot ids it made known."""
        self._status = (dict(status), float(now_s))
        robots = status.get("robots")
        new: list[str] = []
        if isinstance(robots, list):
            new = [str(r) for r in robots if self.add_robot(str(r))]
        return new

    def snapshot(self, now_s: float) -> WorldState:
        """The world at ``now_s`` (s)."""
        arena: tuple[XY, ...] = ()
        obstacles: list[Obstacle] = []
        goal_pos: dict[int, MarkerAction] = {}
        labels: dict[int, str] = {}
        extra: list[MarkerAction] = []
        ignored = 0
        for topic, (store, obstacles_only) in self._stores.items():
            for a in store.active(now_s):
                if a.frame_id not in (WORLD_FRAME, ""):
                    ignored += 1
                    continue
                source = f"{topic}:{a.ns}/{a.marker_id}"
                if obstacles_only or "obstacle" in a.ns:
                    o = _obstacle_of(source, a) if a.kind in _OBSTACLE_KINDS else None
                    if o is None:
                        ignored += 1
                    else:
                        obstacles.append(o)
                elif a.ns == "arena" and a.kind == "line_strip":
                    pts = a.points[:-1] if len(a.points) > 1 and a.points[0] == a.points[-1] else a.points
                    arena = tuple(pts)
                elif a.ns == "goals" and a.kind == "cylinder":
                    goal_pos[a.marker_id] = a
                elif a.ns == "labels" and a.kind == "text":
                    labels[a.marker_id] = a.text
                elif a.ns == "plans":
                    continue  # plans come from /<id>/plan
                elif a.kind in ("line_strip", "line_list", "cylinder", "sphere", "cube", "text", "arrow"):
                    extra.append(a)
                else:
                    ignored += 1
        index = {r: i for i, r in enumerate(self._robots)}
        goals: list[GoalSlot] = []
        radius: dict[str, float] = {}
        for k, a in sorted(goal_pos.items()):
            rid = labels.get(k) or (self._robots[k] if k < len(self._robots) else f"robot{k}")
            r = 0.5 * max(a.scale[0], a.scale[1])
            radius[rid] = r
            goals.append(GoalSlot(rid, index.get(rid, k), a.position[0], a.position[1], r))
        robots = []
        for rid in self._robots:
            if rid in self._poses:
                x, y, th, st = self._poses[rid]
                age = now_s - st
                robots.append(
                    RobotView(
                        rid, index[rid], x, y, th, st, age, age > self.pose_timeout_s,
                        radius.get(rid, self.robot_radius_m),
                    )
                )  # fmt: skip
        plans = [
            PlanView(rid, index[rid], pts, st) for rid in self._robots if rid in self._plans
            for pts, st in (self._plans[rid],)
        ]  # fmt: skip
        status, age = (self._status[0], now_s - self._status[1]) if self._status else (None, math.inf)
        return WorldState(
            now_s, arena, tuple(obstacles), tuple(goals), tuple(plans), tuple(robots), status, age,
            tuple(extra), ignored,
        )  # fmt: skip


# --- the scene ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SceneStyle:
    """Sizes of the scene's shapes (m) and text (px, screen-constant), and the status text's place."""

    line_width_m: float = 0.02
    plan_width_m: float = 0.015
    obstacle_height_m: float = 0.2
    robot_height_m: float = 0.12
    goal_height_m: float = 0.005
    label_height_m: float = 0.3
    font_px: float = 14.0
    status_font_px: float = 16.0
    stale_colour: Colour = (0.6, 0.6, 0.6, 0.6)
    #: Where the status text stands, relative to the arena's top-left corner, m.
    status_offset_m: XY = (0.0, 0.35)


@dataclass(frozen=True)
class Line:
    """Points joined in order (``kind`` ``strip``), closed (``loop``) or in pairs (``list``)."""

    points: tuple[XYZ, ...]
    thickness_m: float
    colour: Colour
    kind: str = "strip"


@dataclass(frozen=True)
class Cylinder:
    """An upright cylinder: its centre (x, y, z), diameter and height, m."""

    centre: XYZ
    diameter_m: float
    height_m: float
    colour: Colour


@dataclass(frozen=True)
class Arrow:
    """An arrow from ``position`` along heading ``yaw_rad``, ``length_m`` long."""

    position: XYZ
    yaw_rad: float
    length_m: float
    diameter_m: float
    colour: Colour


@dataclass(frozen=True)
class Text:
    """A label facing the viewer at ``position``, ``font_px`` high on the screen."""

    position: XYZ
    text: str
    font_px: float
    colour: Colour


@dataclass(frozen=True)
class Entity:
    """One scene entity (Foxglove's ``SceneEntity``), in the ``world`` frame, stamped ``stamp_ns``.

    ``metadata``: (key, value) strings shown by Foxglove's entity inspector (robot id, pose age...).
    """

    entity_id: str
    stamp_ns: int
    lines: tuple[Line, ...] = ()
    cylinders: tuple[Cylinder, ...] = ()
    arrows: tuple[Arrow, ...] = ()
    texts: tuple[Text, ...] = ()
    metadata: tuple[tuple[str, str], ...] = ()


def _ns(t: float) -> int:
    return round(t * 1e9)


def _closed(points: Sequence[XY], z: float) -> tuple[XYZ, ...]:
    return tuple((x, y, z) for x, y in points)


def status_text(world: WorldState) -> str:
    """One line about the planner: state, reason, last solve time, or how long it has been silent."""
    st = world.status
    if st is None:
        return "no planner status yet (/formation/status)"
    parts = [f"{st.get('state', '?')}: {st.get('reason', '')}".strip()]
    replan = st.get("replan")
    if isinstance(replan, Mapping) and replan.get("solve_ms") is not None:
        parts.append(f"solve {float(replan['solve_ms']):.0f} ms ({replan.get('status', '')})")
    if world.status_age_s > 2.0:
        parts.append(f"status {world.status_age_s:.1f} s old")
    return "; ".join(parts)


def scene_entities(world: WorldState, style: SceneStyle | None = None) -> list[Entity]:
    """The scene of ``world``: one entity per thing, ids ``arena``, ``obstacle/<source>``,
    ``goal/<id>``, ``plan/<id>``, ``robot/<id>``, ``marker/<topic:ns/id>`` and ``status``.

    Robots are stamped with their pose's stamp (so a viewer can tell the data's age), plans with the
    plan's stamp, everything else with the snapshot's time.
    """
    s = style or SceneStyle()
    now = _ns(world.stamp_s)
    out: list[Entity] = []
    if world.arena:
        out.append(
            Entity(
                "arena", now, lines=(Line(_closed(world.arena, 0.0), s.line_width_m, ARENA_COLOUR, "loop"),)
            )
        )
    for o in world.obstacles:
        meta = (("source", o.source),)
        if o.is_disc:
            cyl = Cylinder(
                (o.centre[0], o.centre[1], 0.5 * s.obstacle_height_m),
                2 * o.radius_m,
                s.obstacle_height_m,
                (*OBSTACLE_COLOUR[:3], 0.6),
            )
            out.append(Entity(f"obstacle/{o.source}", now, cylinders=(cyl,), metadata=meta))
            continue
        h = s.obstacle_height_m
        verticals = tuple(p for x, y in o.vertices for p in ((x, y, 0.0), (x, y, h)))
        out.append(
            Entity(
                f"obstacle/{o.source}",
                now,
                lines=(
                    Line(_closed(o.vertices, 0.0), s.line_width_m, OBSTACLE_COLOUR, "loop"),
                    Line(_closed(o.vertices, h), s.line_width_m, OBSTACLE_COLOUR, "loop"),
                    Line(verticals, s.line_width_m, OBSTACLE_COLOUR, "list"),
                ),
                metadata=meta,
            )
        )
    for g in world.goals:
        col = robot_colour(g.index)
        out.append(
            Entity(
                f"goal/{g.robot_id}",
                now,
                cylinders=(
                    Cylinder(
                        (g.x, g.y, 0.5 * s.goal_height_m), 2 * g.radius_m, s.goal_height_m, (*col[:3], 0.4)
                    ),
                ),
                texts=(Text((g.x, g.y, s.goal_height_m), f"{g.robot_id} goal", s.font_px, col),),
                metadata=(("robot", g.robot_id),),
            )
        )
    for p in world.plans:
        if len(p.points) < 2:
            continue
        out.append(
            Entity(
                f"plan/{p.robot_id}",
                _ns(p.stamp_s),
                lines=(Line(_closed(p.points, 0.01), s.plan_width_m, robot_colour(p.index)),),
                metadata=(("robot", p.robot_id), ("points", str(len(p.points)))),
            )
        )
    for r in world.robots:
        col = s.stale_colour if r.stale else robot_colour(r.index)
        label = r.robot_id + (f" (pose {r.age_s:.1f} s old)" if r.stale else "")
        h = s.robot_height_m
        out.append(
            Entity(
                f"robot/{r.robot_id}",
                _ns(r.stamp_s),
                cylinders=(Cylinder((r.x, r.y, 0.5 * h), 2 * r.radius_m, h, col),),
                arrows=(Arrow((r.x, r.y, h + 0.01), r.theta, 1.5 * r.radius_m, 0.3 * r.radius_m, col),),
                texts=(Text((r.x, r.y, h + s.label_height_m), label, s.font_px, col),),
                metadata=(
                    ("robot", r.robot_id),
                    ("x_m", f"{r.x:.3f}"),
                    ("y_m", f"{r.y:.3f}"),
                    ("theta_rad", f"{r.theta:.3f}"),
                    ("pose_age_s", f"{r.age_s:.3f}"),
                ),
            )
        )
    for a in world.extra:
        eid = f"marker/{a.ns}/{a.marker_id}"
        z = a.position[2]
        if a.kind in ("line_strip", "line_list"):
            kind = "strip" if a.kind == "line_strip" else "list"
            out.append(
                Entity(eid, now, lines=(Line(_closed(a.points, z), max(a.scale[0], 0.005), a.colour, kind),))
            )
        elif a.kind in ("cylinder", "sphere", "cube"):
            d = max(a.scale[0], a.scale[1])
            out.append(
                Entity(eid, now, cylinders=(Cylinder(a.position, d, max(a.scale[2], 0.005), a.colour),))
            )
        elif a.kind == "text":
            out.append(Entity(eid, now, texts=(Text(a.position, a.text, s.font_px, a.colour),)))
        elif a.kind == "arrow":
            arrow = Arrow(a.position, a.yaw_rad, max(a.scale[0], 0.01), max(a.scale[1], 0.005), a.colour)
            out.append(Entity(eid, now, arrows=(arrow,)))
    if world.arena:
        x0 = min(p[0] for p in world.arena)
        y1 = max(p[1] for p in world.arena)
        pos = (x0 + s.status_offset_m[0], y1 + s.status_offset_m[1], 0.0)
    else:
        pos = (0.0, 0.0, 1.0)
    out.append(
        Entity(
            "status",
            now,
            texts=(Text(pos, status_text(world), s.status_font_px, (1.0, 1.0, 1.0, 1.0)),),
            metadata=tuple(
                (k, str(v)) for k, v in (world.status or {}).items() if k in ("state", "reason", "planner")
            ),
        )
    )
    return out


def entity_deletions(previous_ids: Iterable[str], entities: Sequence[Entity]) -> list[str]:
    """Ids of ``previous_ids`` that ``entities`` no longer has (to delete in the viewer), sorted."""
    now = {e.entity_id for e in entities}
    return sorted(set(previous_ids) - now)


__all__ = [
    "ADD",
    "DELETE",
    "DELETEALL",
    "Arrow",
    "Cylinder",
    "Entity",
    "GoalSlot",
    "Line",
    "MarkerAction",
    "MarkerStore",
    "Obstacle",
    "PlanView",
    "RobotView",
    "SceneStyle",
    "Text",
    "WorldModel",
    "WorldState",
    "entity_deletions",
    "marker_actions_from_msg",
    "scene_entities",
    "status_text",
]
