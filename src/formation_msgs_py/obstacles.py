"""Obstacles that change at run time, as plain data (pure: no ROS import).

Wire form: ``visualization_msgs/MarkerArray`` on ``/formation/obstacles`` (name, type and QoS in
:mod:`formation_msgs_py.names`); :func:`formation_msgs_py.convert.obstacles_from_msg` reads one into
:class:`ObstacleUpdate` values and :func:`formation_msgs_py.convert.obstacles_to_msg` builds one.

Why a MarkerArray: it is a standard interface that names objects (``ns`` + ``id``), carries polygons
(``LINE_STRIP``) and discs (``CYLINDER``), says add / delete / delete-all, has a stamp, a frame and a
``lifetime``, and RViz and Foxglove draw it as it is: what the planner is told is what a viewer shows.

One marker is one obstacle, named ``ns/id`` (``formation-obstacle add box`` sends ``ns = box, id =
0``: name ``box/0``):

===============  =============================================================================================
field            meaning
===============  =============================================================================================
``action``       ``ADD`` (= ``MODIFY``: adds the obstacle or replaces its shape and velocity), ``DELETE``
                 (removes ``ns/id``), ``DELETEALL`` (removes every obstacle of ``ns``; every live one if
                 ``ns`` is empty; never the scenario file's)
``type``         ``LINE_STRIP``: ``points`` are the vertices of a convex polygon (closed or not, either
                 turning sense, 3 to :data:`MAX_VERTICES` distinct points) in the marker's ``pose``
                 (translation and a rotation about z); ``CYLINDER``: a disc at ``pose.position`` of diameter
                 ``scale.x`` (= ``scale.y``), planned as the regular :data:`DISC_SIDES`-gon that contains it
``header``       ``frame_id`` ``world`` (or empty); ``stamp``: the time the shape is where it is given
                 (0: when the planner receives it)
``lifetime``     the obstacle is dropped this long after its stamp unless updated (0: until deleted);
                 the tracker gives its people one, so a person who leaves the view is forgotten
``text``         empty, or a JSON object: ``{"velocity": [vx, vy], "name": "person1"}``; ``velocity`` in
                 m/s in ``world`` (default 0: static), at most :data:`MAX_SPEED_MPS`; ``name`` a label for
                 messages and plots
===============  =============================================================================================

The velocity is sent, not estimated by the planner from successive updates: whoever publishes knows
best (the tracker filters the marker's track, the simulator knows the scenario, a person at a keyboard
moving a box by hand means no motion at all), and an estimate from updates would turn every hand-made
``move`` into a fast moving obstacle. A moving obstacle's shape translates at its velocity from its
stamp; the planners predict it so over their horizon with a margin that grows with the prediction time.

Validation (:func:`check_polygon`, :func:`parse_text`, :class:`ObstacleError` with the reason, naming
the obstacle): NaN or infinite values, fewer than 3 distinct or more than :data:`MAX_VERTICES` vertices,
a polygon that is not convex or crosses itself, an area below :data:`MIN_AREA_M2`, coordinates beyond
:data:`MAX_COORD_M`, another frame, an unknown marker type or action, a speed above
:data:`MAX_SPEED_MPS`, a negative lifetime, text that is not such a JSON object, more than
:data:`MAX_MARKERS` markers in one message. A bad marker is reported and skipped; the others of its
message are used.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

#: Most vertices of one obstacle polygon.
MAX_VERTICES = 64
#: Most markers in one message (more are refused, not silently cut).
MAX_MARKERS = 256
#: Smallest polygon area, m^2 (a sliver is a typing error, not an obstacle).
MIN_AREA_M2 = 1e-4
#: Largest absolute coordinate, m.
MAX_COORD_M = 1000.0
#: Largest obstacle speed, m/s (a person runs at 3; more is a unit error).
MAX_SPEED_MPS = 5.0
#: Longest ``text``, characters.
MAX_TEXT_CHARS = 1024
#: Sides of the polygon that stands for a disc (it contains the disc).
DISC_SIDES = 8
#: Obstacle names (``ns``) follow ROS name rules, so they can be typed on a command line.
_TEXT_KEYS = frozenset({"velocity", "name"})


class ObstacleError(ValueError):
    """An obstacle message or marker that cannot be used; ``name`` is the obstacle (``ns/id``) or ''."""

    def __init__(self, message: str, name: str = "") -> None:
        super().__init__(f"obstacle {name}: {message}" if name else message)
        self.name = name
        self.reason = message


class ObstacleAction(str, Enum):
    ADD = "add"  # add, or replace the shape and velocity of ``ns/id``
    DELETE = "delete"  # remove ``ns/id``
    DELETEALL = "deleteall"  # remove every obstacle of ``ns`` (every live one when ``ns`` is empty)


def obstacle_name(ns: str, marker_id: int) -> str:
    """``ns/id``: how an obstacle is named in the status and in messages."""
    return f"{ns}/{int(marker_id)}"


def split_name(name: str) -> tuple[str, int]:
    """``"box/3"`` -> ``("box", 3)``; a name without ``/id`` is id 0 (``"box"`` -> ``("box", 0)``).

    Raises
    ------
    ObstacleError
        For an empty namespace or an id that is not an integer.
    """
    ns, sep, tail = name.rpartition("/")
    if not sep:
        ns, tail = name, "0"
    if not ns.strip():
        raise ObstacleError(f"obstacle name must be NS or NS/ID, got {name!r}")
    try:
        mid = int(tail)
    except ValueError:
        raise ObstacleError(f"obstacle id must be an integer (name NS/ID), got {name!r}") from None
    if not -(2**31) <= mid < 2**31:
        raise ObstacleError(f"obstacle id must fit an int32, got {mid}")
    return ns, mid


@dataclass(frozen=True)
class ObstacleUpdate:
    """One marker of ``/formation/obstacles``, checked.

    Attributes
    ----------
    action : ObstacleAction
    ns, marker_id : str, int
        The obstacle's name (:func:`obstacle_name`).
    vertices : tuple of (x, y)
        Counter-clockwise vertices in ``world`` at ``stamp_ns``, m (ADD only).
    velocity : (vx, vy)
        m/s.
    stamp_ns : int
        When the vertices are where they are, ns of ROS time (0: unstamped).
    lifetime_s : float
        Dropped this long after its stamp unless updated, s (0: never).
    label : str
        The ``name`` of the text, for messages.
    disc : (cx, cy, radius) or None
        The disc a ``CYLINDER`` described (its polygon is in ``vertices``).
    """

    action: ObstacleAction
    ns: str
    marker_id: int = 0
    vertices: tuple[tuple[float, float], ...] = ()
    velocity: tuple[float, float] = (0.0, 0.0)
    stamp_ns: int = 0
    lifetime_s: float = 0.0
    label: str = ""
    disc: tuple[float, float, float] | None = None

    @property
    def name(self) -> str:
        return obstacle_name(self.ns, self.marker_id)

    @property
    def moving(self) -> bool:
        return self.velocity != (0.0, 0.0)

    def text(self) -> str:
        """The marker ``text`` of this update (:func:`format_text`)."""
        return format_text(self.velocity, self.label)


def _finite(v: Any, where: str, name: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ObstacleError(f"{where} must be a number, got {v!r}", name)
    x = float(v)
    if not math.isfinite(x):
        raise ObstacleError(f"{where} must be finite, got {v!r}", name)
    return x


def _cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def check_polygon(points: Sequence[Sequence[float]], name: str = "") -> tuple[tuple[float, float], ...]:
    """The counter-clockwise vertices of a convex polygon given by ``points`` (x, y), m.

    A repeated last point (a closed strip), repeated consecutive points and collinear middle points
    are dropped; either turning sense is accepted.

    Raises
    ------
    ObstacleError
        For NaN or infinite values, coordinates beyond :data:`MAX_COORD_M`, fewer than 3 distinct or
        more than :data:`MAX_VERTICES` points, a polygon that is not convex or crosses itself, or an area
        below :data:`MIN_AREA_M2`.
    """
    if len(points) > MAX_VERTICES + 1:
        raise ObstacleError(f"{len(points)} points, more than {MAX_VERTICES} vertices", name)
    pts: list[tuple[float, float]] = []
    for k, p in enumerate(points):
        if len(p) < 2:
            raise ObstacleError(f"point {k} must be [x, y], got {list(p)!r}", name)
        x, y = _finite(p[0], f"point {k} x", name), _finite(p[1], f"point {k} y", name)
        if abs(x) > MAX_COORD_M or abs(y) > MAX_COORD_M:
            raise ObstacleError(f"point {k} ({x:g}, {y:g}) is more than {MAX_COORD_M:g} m out", name)
        if not pts or math.hypot(x - pts[-1][0], y - pts[-1][1]) > 1e-9:
            pts.append((x, y))
    if len(pts) > 1 and math.hypot(pts[0][0] - pts[-1][0], pts[0][1] - pts[-1][1]) <= 1e-9:
        pts.pop()  # a closed LINE_STRIP repeats its first point
    if len(pts) > MAX_VERTICES:
        raise ObstacleError(f"{len(pts)} vertices, more than {MAX_VERTICES}", name)
    if len(pts) < 3:
        raise ObstacleError(f"a polygon needs at least 3 distinct vertices, got {len(pts)}", name)
    area2 = sum(pts[i][0] * pts[i - 1][1] - pts[i - 1][0] * pts[i][1] for i in range(len(pts)))
    area = -0.5 * area2  # shoelace with (i-1, i) order: positive for counter-clockwise
    if abs(area) < MIN_AREA_M2:
        raise ObstacleError(f"polygon area {abs(area):.3g} m^2 is below {MIN_AREA_M2:g} m^2", name)
    if area < 0:
        pts.reverse()
    scale = max(max(abs(p[0]), abs(p[1])) for p in pts) + 1.0
    eps = 1e-12 * scale * scale
    kept: list[tuple[float, float]] = []
    n = len(pts)
    for i in range(n):
        c = _cross(pts[i - 1], pts[i], pts[(i + 1) % n])
        if c < -eps:
            raise ObstacleError(
                f"polygon is not convex (it turns the other way at vertex {i}, ({pts[i][0]:g}, "
                f"{pts[i][1]:g})); send a non-convex shape as several convex obstacles",
                name,
            )
        if c > eps:
            kept.append(pts[i])
    if len(kept) < 3:
        raise ObstacleError("polygon is degenerate (its vertices are collinear)", name)
    # Every turn is to the left; a convex polygon turns once in all (a star-shaped self-crossing
    # outline turns twice or more).
    turn = 0.0
    m = len(kept)
    for i in range(m):
        pa, pb, pc = kept[i - 1], kept[i], kept[(i + 1) % m]
        dot = (pb[0] - pa[0]) * (pc[0] - pb[0]) + (pb[1] - pa[1]) * (pc[1] - pb[1])
        turn += math.atan2(_cross(pa, pb, pc), dot)
    if turn > 2 * math.pi + 1e-6:
        raise ObstacleError(f"polygon crosses itself (it winds {turn / (2 * math.pi):.0f} times)", name)
    return tuple(kept)


def disc_vertices(
    cx: float, cy: float, radius: float, sides: int = DISC_SIDES
) -> tuple[tuple[float, float], ...]:
    """Counter-clockwise vertices of the regular ``sides``-gon that contains the disc (m)."""
    r = float(radius) / math.cos(math.pi / sides)
    return tuple(
        (
            cx + r * math.cos(2 * math.pi * k / sides + math.pi / sides),
            cy + r * math.sin(2 * math.pi * k / sides + math.pi / sides),
        )
        for k in range(sides)
    )


def check_disc(cx: Any, cy: Any, radius: Any, name: str = "") -> tuple[float, float, float]:
    """A disc's ``(cx, cy, radius)`` checked (finite, in range, radius > 0 and at most 10 m)."""
    x, y = _finite(cx, "disc centre x", name), _finite(cy, "disc centre y", name)
    r = _finite(radius, "disc radius", name)
    if not 0.005 <= r <= 10.0:
        raise ObstacleError(f"disc radius must be in [0.005, 10] m, got {r:g}", name)
    if abs(x) > MAX_COORD_M or abs(y) > MAX_COORD_M:
        raise ObstacleError(f"disc centre ({x:g}, {y:g}) is more than {MAX_COORD_M:g} m out", name)
    return x, y, r


def check_velocity(v: Any, name: str = "") -> tuple[float, float]:
    """``[vx, vy]`` (m/s) checked: two finite numbers, speed at most :data:`MAX_SPEED_MPS`."""
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise ObstacleError(f"velocity must be [vx, vy] in m/s, got {v!r}", name)
    vx, vy = _finite(v[0], "velocity[0]", name), _finite(v[1], "velocity[1]", name)
    if math.hypot(vx, vy) > MAX_SPEED_MPS:
        raise ObstacleError(
            f"speed {math.hypot(vx, vy):.3g} m/s is above {MAX_SPEED_MPS:g} m/s (a unit error?)", name
        )
    return vx, vy


def _reject_constant(c: str) -> float:
    raise ValueError(f"{c} is not a number")


def parse_text(text: str, name: str = "") -> tuple[tuple[float, float], str]:
    """``(velocity, label)`` of a marker's ``text`` (empty: static, no label).

    Raises
    ------
    ObstacleError
        For text that is not a JSON object of the keys ``velocity`` and ``name``, or bad values.
    """
    if not text or not text.strip():
        return (0.0, 0.0), ""
    if len(text) > MAX_TEXT_CHARS:
        raise ObstacleError(f"text is {len(text)} characters long, more than {MAX_TEXT_CHARS}", name)
    try:
        d = json.loads(text, parse_constant=_reject_constant)
    except ValueError as ex:
        raise ObstacleError(
            f'text must be empty or a JSON object {{"velocity": [vx, vy], "name": ...}}: {ex}', name
        ) from None
    if not isinstance(d, Mapping):
        raise ObstacleError(f"text must be a JSON object, got {type(d).__name__}", name)
    unknown = sorted(str(k) for k in d if k not in _TEXT_KEYS)
    if unknown:
        raise ObstacleError(f"unknown text key(s) {unknown}; allowed: {sorted(_TEXT_KEYS)}", name)
    vel = check_velocity(d["velocity"], name) if "velocity" in d else (0.0, 0.0)
    label = d.get("name", "")
    if not isinstance(label, str):
        raise ObstacleError(f"text name must be a string, got {label!r}", name)
    return vel, label[:100]


def format_text(velocity: tuple[float, float], label: str = "") -> str:
    """The marker ``text`` for a velocity (m/s) and a label (what :func:`parse_text` reads back)."""
    d: dict[str, Any] = {}
    if velocity != (0.0, 0.0):
        d["velocity"] = [float(velocity[0]), float(velocity[1])]
    if label:
        d["name"] = label
    return json.dumps(d, allow_nan=False) if d else ""


def check_lifetime(lifetime_s: float, name: str = "") -> float:
    life = _finite(lifetime_s, "lifetime", name)
    if life < 0:
        raise ObstacleError(f"lifetime must be >= 0 s (0: until deleted), got {life:g}", name)
    return life


def add_update(
    name: str,
    vertices: Sequence[Sequence[float]] | None = None,
    disc: tuple[float, float, float] | None = None,
    velocity: Sequence[float] = (0.0, 0.0),
    stamp_ns: int = 0,
    lifetime_s: float = 0.0,
    label: str = "",
) -> ObstacleUpdate:
    """A checked ADD of obstacle ``name`` (``NS`` or ``NS/ID``): a polygon or a disc ``(cx, cy, r)``."""
    ns, mid = split_name(name)
    full = obstacle_name(ns, mid)
    if (vertices is None) == (disc is None):
        raise ObstacleError("give either vertices or a disc", full)
    if disc is not None:
        d = check_disc(*disc, name=full)
        verts = disc_vertices(*d)
    else:
        assert vertices is not None
        d = None
        verts = check_polygon(vertices, full)
    return ObstacleUpdate(
        ObstacleAction.ADD,
        ns,
        mid,
        verts,
        check_velocity(list(velocity), full),
        int(stamp_ns),
        check_lifetime(lifetime_s, full),
        label,
        d,
    )


def delete_update(name: str) -> ObstacleUpdate:
    """A DELETE of obstacle ``name``."""
    ns, mid = split_name(name)
    return ObstacleUpdate(ObstacleAction.DELETE, ns, mid)


def delete_all_update(ns: str = "") -> ObstacleUpdate:
    """A DELETEALL of namespace ``ns`` (every live obstacle when empty)."""
    return ObstacleUpdate(ObstacleAction.DELETEALL, ns, 0)
