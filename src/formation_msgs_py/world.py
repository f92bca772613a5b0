"""What every robot's safety filter needs to know of the world, on ``/formation/world`` (pure: no ROS).

The planner publishes it (``std_msgs/String``, JSON, reliable and transient local: a driver that starts
late gets the newest one) whenever the obstacles change: the arena, ``d_min``, every robot's radius and
the obstacles where they are at ``t_ref`` with their velocities. A driver keeps its own robot clear of
them and of the other robots (whose poses it subscribes to itself, so the filter works without the
planner in the loop). Schema ``formation_world/1``::

    {"schema": "formation_world/1", "t_ref": 1797.5, "arena": [-3.5, 3.5, -1.5, 1.5], "d_min": 0.2,
     "robots": {"jetbot1": 0.08, ...},
     "obstacles": [{"name": "box", "vertices": [[x, y], ...], "velocity": [vx, vy]}, ...]}

Entry points: :class:`WorldInfo`, :func:`world_to_json`, :func:`world_from_json` (raises
:class:`WorldError` with a reason for anything malformed, oversized or non-finite).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

WORLD_SCHEMA = "formation_world/1"
#: Bounds on a message (a hostile one must not cost a driver more than this).
MAX_CHARS = 200_000
MAX_ROBOTS = 64
MAX_OBSTACLES = 256
MAX_VERTICES = 64


class WorldError(ValueError):
    """A ``/formation/world`` message that cannot be used (the reason says why)."""


@dataclass(frozen=True)
class WorldInfo:
    """The world as a driver's safety filter sees it.

    Attributes
    ----------
    t_ref : float
        Time of the obstacle positions, s (ROS time).
    arena : tuple (x_min, x_max, y_min, y_max)
        The floor's walls, m.
    d_min : float
        Smallest allowed centre distance of two robots, m.
    robots : mapping of str to float
        Every robot's id and radius, m.
    obstacles : tuple of (name, vertices, velocity)
        Convex polygons (vertices (K, 2) as tuples) and their velocities, m and m/s.
    """

    t_ref: float
    arena: tuple[float, float, float, float]
    d_min: float
    robots: Mapping[str, float]
    obstacles: tuple[tuple[str, tuple[tuple[float, float], ...], tuple[float, float]], ...] = field(
        default=()
    )


def world_to_json(info: WorldInfo) -> str:
    return json.dumps(
        {
            "schema": WORLD_SCHEMA,
            "t_ref": info.t_ref,
            "arena": list(info.arena),
            "d_min": info.d_min,
            "robots": dict(info.robots),
            "obstacles": [
                {"name": n, "vertices": [list(v) for v in verts], "velocity": list(vel)}
                for n, verts, vel in info.obstacles
            ],
        },
        allow_nan=False,
    )


def _num(v: Any, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise WorldError(f"{what} must be a number, got {type(v).__name__}")
    f = float(v)
    if not math.isfinite(f):
        raise WorldError(f"{what} must be finite, got {f}")
    return f


def _pair(v: Any, what: str) -> tuple[float, float]:
    if not isinstance(v, Sequence) or isinstance(v, str) or len(v) != 2:
        raise WorldError(f"{what} must be [x, y], got {str(v)[:60]}")
    return _num(v[0], what), _num(v[1], what)


def world_from_json(text: str) -> WorldInfo:
    """Parse and check a ``/formation/world`` message."""
    if len(text) > MAX_CHARS:
        raise WorldError(f"message of {len(text)} characters (at most {MAX_CHARS})")
    try:
        d = json.loads(text)
    except (ValueError, RecursionError) as ex:
        raise WorldError(f"not JSON: {str(ex)[:100]}") from None
    if not isinstance(d, Mapping) or d.get("schema") != WORLD_SCHEMA:
        raise WorldError(f"not a {WORLD_SCHEMA} message")
    arena = d.get("arena")
    if not isinstance(arena, Sequence) or len(arena) != 4:
        raise WorldError("arena must be [x_min, x_max, y_min, y_max]")
    a = tuple(_num(v, "arena") for v in arena)
    if not (a[0] < a[1] and a[2] < a[3]):
        raise WorldError(f"arena {list(a)} is empty")
    d_min = _num(d.get("d_min"), "d_min")
    if d_min <= 0:
        raise WorldError(f"d_min must be > 0, got {d_min}")
    robots = d.get("robots")
    if not isinstance(robots, Mapping) or not robots or len(robots) > MAX_ROBOTS:
        raise WorldError(f"robots must map 1 to {MAX_ROBOTS} ids to radii")
    radii: dict[str, float] = {}
    for k, r in robots.items():
        if not isinstance(k, str) or not k or len(k) > 64:
            raise WorldError(f"robot id {str(k)[:40]!r} is not a short string")
        radii[k] = _num(r, f"robots.{k}")
        if radii[k] <= 0:
            raise WorldError(f"robots.{k} radius must be > 0")
    raw = d.get("obstacles", [])
    if not isinstance(raw, Sequence) or isinstance(raw, str) or len(raw) > MAX_OBSTACLES:
        raise WorldError(f"obstacles must be a list of at most {MAX_OBSTACLES}")
    obs = []
    for i, o in enumerate(raw):
        if not isinstance(o, Mapping):
            raise WorldError(f"obstacles[{i}] must be a mapping")
        verts = o.get("vertices")
        if not isinstance(verts, Sequence) or isinstance(verts, str) or not 3 <= len(verts) <= MAX_VERTICES:
            raise WorldError(f"obstacles[{i}].vertices must list 3 to {MAX_VERTICES} points")
        pts = tuple(_pair(v, f"obstacles[{i}].vertices") for v in verts)
        vel = _pair(o.get("velocity", [0.0, 0.0]), f"obstacles[{i}].velocity")
        obs.append((str(o.get("name", f"obstacle {i}"))[:64], pts, vel))
    return WorldInfo(_num(d.get("t_ref", 0.0), "t_ref"), (a[0], a[1], a[2], a[3]), d_min, radii, tuple(obs))
