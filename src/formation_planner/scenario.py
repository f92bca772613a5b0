"""The scenario model: arena, robots, obstacles, formation, weights, limits (``config/scenarios/*.yaml``).

Entry points
------------
:func:`load_scenario`
    Read and validate a scenario YAML file into a frozen :class:`Scenario`.
:func:`scenario_from_dict`
    The same from a mapping (used by the planner node for goals that arrive on a topic).
:func:`validate_goals`
    Check a goal assignment against a scenario's arena, obstacles and separation, with reasons.

Every error is a :class:`~formation_planner.exceptions.ScenarioError` whose message names the key and
the value (``robots[1].start``, ``obstacles[0].vertices``...).

YAML keys (units: metres, radians, seconds)::

    name: seed_4
    arena: {x: [-3.5, 3.5], y: [-1.5, 1.5]}
    robots:
      - {id: jetbot1, radius: 0.08, start: [3.0, 0.41, 3.1416], goal: [-2.5, 0.41]}
    obstacles:
      - {vertices: [[1.0, -0.4], [2.0, -0.4], [2.0, 0.6], [1.0, 0.6]]}
      - {L: [[1, 0], [0, 1], [0, -1], [-1, 0]], b: [2, 0.6, 0.4, -1]}   # interior {p : L p <= b}
      - {vertices: [...], velocity: [0.0, 0.2], appears: 5.0}   # moves at 0.2 m/s; there from t = 5 s
      - {disc: {centre: [0.5, 1.2], radius: 0.25}, velocity: [0.0, -0.3]}   # a person walking
    formation: {leader: jetbot1, offsets: {jetbot2: [0.0, -0.55]}}   # world-frame r_lf
    # or  formation: {leader: jetbot1, shape: triangle, spacing: 0.55, heading: 3.1416, centre: [-2.7, 0.2]}
    weights: {goal: 0.35, smooth: 0.45, ref: 0.1, leader: 0.1}
    limits: {v_max: 0.3, omega_max: 2.0}
    d_min: 0.2
    planner: {kind: milp, milp: {dt: 0.2, horizon: 16}}
    sim: {replan_period: 0.1}
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .config import as_float, as_vector, check_keys, from_mapping, load_yaml
from .exceptions import GeometryError, ScenarioError
from .geometry import ConvexPolygon, signed_distance
from .settings import PlannerSettings, SimSettings
from .shapes import FormationShape, assign_slots, formation_slots
from .world import ObstacleMotion, World, disc_polygon

FloatArray = NDArray[np.float64]

#: Robot ids become ROS namespaces, so they follow ROS name rules.
ROBOT_ID_PATTERN = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class Arena:
    """Axis-aligned floor area in which every robot body must stay, metres."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def contains(self, p: Sequence[float] | FloatArray, margin: float = 0.0) -> bool:
        """True when point ``p`` is at least ``margin`` inside every edge."""
        return bool(
            self.x_min + margin <= p[0] <= self.x_max - margin
            and self.y_min + margin <= p[1] <= self.y_max - margin
        )

    @property
    def width(self) -> float:
        return self.x_max - self.x_min

    @property
    def height(self) -> float:
        return self.y_max - self.y_min


@dataclass(frozen=True)
class Robot:
    """One robot: id (its ROS namespace), body radius (m), start pose (x, y, theta) and goal (x, y)."""

    id: str
    radius: float
    start: tuple[float, float, float]
    goal: tuple[float, float]


@dataclass(frozen=True)
class Formation:
    """Leader-follower formation of the seed's C4 term.

    ``offsets[f]`` is the desired world-frame position of follower ``f`` relative to the leader
    (``r_lf`` in the seed, eq. 21). The leader has no offset.
    """

    leader: str
    offsets: Mapping[str, tuple[float, float]] = field(default_factory=lambda: MappingProxyType({}))

    def __reduce__(self) -> tuple[type[Formation], tuple[str, Mapping[str, tuple[float, float]]]]:
        # a read-only mapping does not pickle: ship a copy (scenarios go to the solver process)
        return (_formation, (self.leader, dict(self.offsets)))  # type: ignore[return-value]


def _formation(leader: str, offsets: dict[str, tuple[float, float]]) -> Formation:
    """Unpickle a :class:`Formation` (its offsets read-only again)."""
    return Formation(leader, MappingProxyType(offsets))


@dataclass(frozen=True)
class Weights:
    """Cost weights of the seed (§3.2.2, normalised as in §4.3): goal C1, smoothness C2, reference
    C3, leader C4."""

    goal: float = field(default=0.35, metadata={"ge": 0.0})
    smooth: float = field(default=0.45, metadata={"ge": 0.0})
    ref: float = field(default=0.1, metadata={"ge": 0.0})
    leader: float = field(default=0.1, metadata={"ge": 0.0})

    def validate(self, where: str) -> None:
        if self.goal + self.smooth + self.ref + self.leader <= 0:
            raise ScenarioError(f"{where}: at least one weight must be positive, got {self}")

    def normalised(self) -> Weights:
        s = self.goal + self.smooth + self.ref + self.leader
        return Weights(self.goal / s, self.smooth / s, self.ref / s, self.leader / s)


@dataclass(frozen=True)
class Limits:
    """Unicycle input limits: ``v_min <= v <= v_max`` (m/s), ``|omega| <= omega_max`` (rad/s)."""

    v_max: float = field(default=0.3, metadata={"gt": 0.0})
    omega_max: float = field(default=2.0, metadata={"gt": 0.0})
    v_min: float = field(default=0.0, metadata={"le": 0.0})

    def validate(self, where: str) -> None:
        if self.v_min < -self.v_max:
            raise ScenarioError(f"{where}.v_min ({self.v_min}) must be >= -v_max ({-self.v_max})")


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario. Robots keep the order of the file; obstacles are raw (not inflated).

    Attributes
    ----------
    d_min : float
        Smallest allowed distance between two robot centres, m (the seed: two radii times a safety
        factor).
    """

    name: str
    arena: Arena
    robots: tuple[Robot, ...]
    obstacles: tuple[ConvexPolygon, ...]
    formation: Formation
    weights: Weights
    limits: Limits
    d_min: float
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    sim: SimSettings = field(default_factory=SimSettings)
    description: str = ""
    obstacle_motion: tuple[ObstacleMotion, ...] = ()  # empty: every obstacle static, always there
    obstacle_names: tuple[str, ...] = ()

    @property
    def dynamic(self) -> bool:
        """Whether some obstacle moves, appears or disappears."""
        return bool(self.obstacle_motion)

    def motion(self, k: int) -> ObstacleMotion:
        return self.obstacle_motion[k] if self.obstacle_motion else ObstacleMotion()

    def static_world(self) -> World:
        """The obstacles that never move and are always there (what a planner node starts from: the
        others arrive on the obstacle topic, stamped)."""
        keep = [k for k in range(len(self.obstacles)) if self.motion(k) == ObstacleMotion()]
        names = tuple(self.obstacle_names[k] if self.obstacle_names else f"obstacle {k}" for k in keep)
        return World(tuple(self.obstacles[k] for k in keep), np.zeros((len(keep), 2)), 0.0, names)

    def world_at(self, t: float) -> World:
        """The obstacles that exist at ``t`` (the scenario's clock, s), where they are then."""
        keep = [k for k in range(len(self.obstacles)) if self.motion(k).exists(t)]
        vel = np.array([self.motion(k).velocity for k in keep], dtype=float).reshape(-1, 2)
        names = tuple(self.obstacle_names[k] if self.obstacle_names else f"obstacle {k}" for k in keep)
        return World(tuple(self.obstacles[k] for k in keep), vel, 0.0, names).at(t)

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(r.id for r in self.robots)

    @property
    def radii(self) -> FloatArray:
        return np.array([r.radius for r in self.robots])

    @property
    def starts(self) -> FloatArray:
        """Start poses, shape (R, 3)."""
        return np.array([r.start for r in self.robots], dtype=float)

    @property
    def goals(self) -> FloatArray:
        """Goal positions, shape (R, 2)."""
        return np.array([r.goal for r in self.robots], dtype=float)

    def robot(self, robot_id: str) -> Robot:
        for r in self.robots:
            if r.id == robot_id:
                return r
        raise ScenarioError(f"unknown robot id {robot_id!r}; robots are {list(self.ids)}")

    def with_goals(
        self, goals: Mapping[str, Sequence[float]], formation: Formation | None = None
    ) -> Scenario:
        """A copy with new goals (and optionally a new formation), validated like a file's goals."""
        validate_goals(self, goals)
        robots = tuple(
            replace(r, goal=(float(goals[r.id][0]), float(goals[r.id][1]))) if r.id in goals else r
            for r in self.robots
        )
        new = replace(self, robots=robots, formation=formation or self.formation)
        if formation is not None:
            _check_formation_ids(new.formation, new.ids, "formation")
        return new

    def with_starts(self, starts: Mapping[str, Sequence[float]]) -> Scenario:
        """A copy with new start poses (no validation against obstacles: used for measured poses)."""
        robots = tuple(
            replace(r, start=(float(starts[r.id][0]), float(starts[r.id][1]), float(starts[r.id][2])))
            if r.id in starts
            else r
            for r in self.robots
        )
        return replace(self, robots=robots)


_TOP_KEYS = frozenset(
    {
        "name",
        "description",
        "arena",
        "robots",
        "obstacles",
        "formation",
        "weights",
        "limits",
        "d_min",
        "planner",
        "sim",
    }
)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate the scenario YAML at ``path``.

    Raises
    ------
    ScenarioError
        With the file name, the key and the value at fault.
    """
    p = Path(path)
    data = load_yaml(p)
    try:
        return scenario_from_dict(data, default_name=p.stem)
    except ScenarioError as ex:
        raise ScenarioError(f"{p}: {ex}") from None


def _parse_arena(d: Any) -> Arena:
    if not isinstance(d, Mapping):
        raise ScenarioError(f"arena must be a mapping {{x: [min, max], y: [min, max]}}, got {d!r}")
    check_keys(d, {"x", "y"}, "arena")
    if "x" not in d or "y" not in d:
        raise ScenarioError(f"arena needs both x and y ranges, got {dict(d)!r}")
    x = as_vector(d["x"], "arena.x", 2)
    y = as_vector(d["y"], "arena.y", 2)
    if not x[0] < x[1]:
        raise ScenarioError(f"arena.x must be [min, max] with min < max, got {list(x)}")
    if not y[0] < y[1]:
        raise ScenarioError(f"arena.y must be [min, max] with min < max, got {list(y)}")
    return Arena(x[0], x[1], y[0], y[1])


def _parse_motion(d: Mapping[str, Any], where: str) -> ObstacleMotion:
    vel = as_vector(d["velocity"], f"{where}.velocity", 2) if "velocity" in d else (0.0, 0.0)
    appears = as_float(d.get("appears", 0.0), f"{where}.appears", ge=0.0)
    gone = d.get("disappears")
    disappears = math.inf if gone is None else as_float(gone, f"{where}.disappears", gt=appears)
    if not all(math.isfinite(v) for v in vel):
        raise ScenarioError(f"{where}.velocity must be finite m/s, got {list(vel)}")
    return ObstacleMotion((float(vel[0]), float(vel[1])), appears, disappears)


def _parse_obstacle(d: Any, where: str) -> ConvexPolygon:
    if not isinstance(d, Mapping):
        raise ScenarioError(f"{where} must be a mapping with 'vertices' or 'L' and 'b', got {d!r}")
    check_keys(d, {"vertices", "L", "b", "disc", "name", "velocity", "appears", "disappears"}, where)
    try:
        if "disc" in d:
            if "vertices" in d or "L" in d or "b" in d:
                raise ScenarioError(f"{where}: give one of 'vertices', 'L' and 'b', or 'disc'")
            disc = d["disc"]
            if not isinstance(disc, Mapping):
                raise ScenarioError(f"{where}.disc must be a mapping {{centre, radius}}, got {disc!r}")
            check_keys(disc, {"centre", "center", "radius"}, f"{where}.disc")
            c = as_vector(disc.get("centre", disc.get("center")), f"{where}.disc.centre", 2)
            r = as_float(disc.get("radius"), f"{where}.disc.radius", gt=0.0)
            return disc_polygon(c, r)
        if "vertices" in d:
            if "L" in d or "b" in d:
                raise ScenarioError(f"{where}: give either 'vertices' or 'L' and 'b', not both")
            v = d["vertices"]
            if not isinstance(v, list) or not all(isinstance(q, list) for q in v):
                raise ScenarioError(f"{where}.vertices must be a list of [x, y] pairs, got {v!r}")
            pts = [as_vector(q, f"{where}.vertices[{i}]", 2) for i, q in enumerate(v)]
            return ConvexPolygon.from_vertices(pts)
        if "L" in d and "b" in d:
            L = d["L"]
            if not isinstance(L, list) or not all(isinstance(q, list) for q in L):
                raise ScenarioError(f"{where}.L must be a list of [a, b] rows, got {L!r}")
            rows = [as_vector(q, f"{where}.L[{i}]", 2) for i, q in enumerate(L)]
            b = d["b"]
            if not isinstance(b, list):
                raise ScenarioError(f"{where}.b must be a list of numbers, got {b!r}")
            bs = [as_float(q, f"{where}.b[{i}]") for i, q in enumerate(b)]
            return ConvexPolygon.from_halfspaces(rows, bs)
    except GeometryError as ex:
        raise ScenarioError(f"{where}: {ex}") from None
    raise ScenarioError(f"{where} needs 'vertices' or both 'L' and 'b', got keys {sorted(d)}")


def _parse_robot(d: Any, where: str) -> dict[str, Any]:
    if not isinstance(d, Mapping):
        raise ScenarioError(f"{where} must be a mapping {{id, radius, start, goal}}, got {d!r}")
    check_keys(d, {"id", "radius", "start", "goal"}, where)
    for k in ("id", "radius", "start"):
        if k not in d:
            raise ScenarioError(f"{where} is missing '{k}'")
    rid = d["id"]
    if not isinstance(rid, str) or not ROBOT_ID_PATTERN.match(rid):
        raise ScenarioError(
            f"{where}.id must be a ROS-name-safe string (letter, then letters, digits or _), got {rid!r}"
        )
    radius = as_float(d["radius"], f"{where}.radius", gt=0.0)
    s = as_vector(d["start"], f"{where}.start", (2, 3))
    start = (s[0], s[1], s[2] if len(s) == 3 else 0.0)
    goal = None
    if "goal" in d and d["goal"] is not None:
        g = as_vector(d["goal"], f"{where}.goal", (2, 3))
        goal = (g[0], g[1])
    return {"id": rid, "radius": radius, "start": start, "goal": goal}


def _check_formation_ids(f: Formation, ids: Sequence[str], where: str) -> None:
    if f.leader not in ids:
        raise ScenarioError(f"{where}.leader {f.leader!r} is not a robot id; robots are {list(ids)}")
    for k in f.offsets:
        if k not in ids:
            raise ScenarioError(f"{where}.offsets names unknown robot {k!r}; robots are {list(ids)}")
        if k == f.leader:
            raise ScenarioError(f"{where}.offsets must not give the leader {k!r} an offset")


def _parse_formation(
    d: Any,
    robots: list[dict[str, Any]],
    where: str = "formation",
    obstacles: tuple[ConvexPolygon, ...] = (),
    arena: Arena | None = None,
) -> tuple[Formation, dict[str, tuple[float, float]]]:
    """Returns the formation and goals for robots that had none (from a named shape: slots assigned by
    the obstacle-aware path lengths from the starts when the arena is given)."""
    ids = [r["id"] for r in robots]
    if d is None:
        d = {}
    if not isinstance(d, Mapping):
        raise ScenarioError(f"{where} must be a mapping, got {d!r}")
    check_keys(d, {"leader", "offsets", "shape", "spacing", "heading", "centre", "center"}, where)
    leader = d.get("leader", ids[0])
    if not isinstance(leader, str) or leader not in ids:
        raise ScenarioError(f"{where}.leader {leader!r} is not a robot id; robots are {ids}")
    missing_goal = [r["id"] for r in robots if r["goal"] is None]
    new_goals: dict[str, tuple[float, float]] = {}
    if "offsets" in d:
        if "shape" in d:
            raise ScenarioError(f"{where}: give either 'offsets' or 'shape', not both")
        offs = d["offsets"]
        if not isinstance(offs, Mapping):
            raise ScenarioError(f"{where}.offsets must map robot ids to [dx, dy], got {offs!r}")
        offsets = {str(k): as_vector(v, f"{where}.offsets.{k}", 2) for k, v in offs.items()}
        pairs: dict[str, tuple[float, float]] = {k: (v[0], v[1]) for k, v in offsets.items()}
        f = Formation(leader, MappingProxyType(pairs))
        _check_formation_ids(f, ids, where)
        if missing_goal:
            raise ScenarioError(
                f"robots {missing_goal} have no goal (a goal is needed unless formation has a shape)"
            )
        return f, new_goals
    if "shape" in d:
        shape = d["shape"]
        spacing = as_float(d.get("spacing", 0.55), f"{where}.spacing", gt=0.0)
        starts = np.array([r["start"][:2] for r in robots])
        centre_key = "centre" if "centre" in d else "center"
        if centre_key in d:
            centre = np.array(as_vector(d[centre_key], f"{where}.{centre_key}", 2))
        elif not missing_goal:
            centre = np.array([r["goal"] for r in robots]).mean(axis=0)
        else:
            raise ScenarioError(f"robots {missing_goal} have no goal: give each a goal or {where}.centre")
        if "heading" in d:
            heading = as_float(d["heading"], f"{where}.heading")
        else:
            travel = centre - starts.mean(axis=0)
            heading = math.atan2(travel[1], travel[0]) if np.linalg.norm(travel) > 1e-9 else 0.0
        try:
            slots = formation_slots(
                FormationShape(shape) if shape in [m.value for m in FormationShape] else shape,
                len(robots),
                spacing,
                centre,
                heading,
            )
        except ScenarioError as ex:
            raise ScenarioError(f"{where}: {ex}") from None
        if missing_goal:
            if len(missing_goal) != len(robots):
                raise ScenarioError(
                    f"robots {missing_goal} have no goal: with a shape, give every robot a goal or none"
                )
            lengths = None
            if arena is not None and obstacles:
                from .guide import path_lengths  # (guide needs the scenario module's Arena)

                radii = np.array([r["radius"] for r in robots], dtype=float)
                lengths = path_lengths(obstacles, arena, starts, radii, slots)
            assign = assign_slots(starts, slots, lengths)
            for r, k in zip(robots, assign, strict=True):
                new_goals[r["id"]] = (float(slots[k][0]), float(slots[k][1]))
            goals = np.array([new_goals[i] for i in ids])
        else:
            goals = np.array([r["goal"] for r in robots])
            assign = assign_slots(goals, slots)
            goals = slots[assign]
        li = ids.index(leader)
        slot_offsets: dict[str, tuple[float, float]] = {
            rid: (float(goals[i][0] - goals[li][0]), float(goals[i][1] - goals[li][1]))
            for i, rid in enumerate(ids)
            if rid != leader
        }
        return Formation(leader, MappingProxyType(slot_offsets)), new_goals
    if missing_goal:
        raise ScenarioError(
            f"robots {missing_goal} have no goal (a goal is needed unless formation has a shape)"
        )
    g = {r["id"]: r["goal"] for r in robots}
    rel: dict[str, tuple[float, float]] = {
        rid: (float(g[rid][0] - g[leader][0]), float(g[rid][1] - g[leader][1]))
        for rid in ids
        if rid != leader
    }
    return Formation(leader, MappingProxyType(rel)), new_goals


def scenario_from_dict(data: Mapping[str, Any], default_name: str = "scenario") -> Scenario:
    """Validate a scenario mapping (the parsed YAML) into a :class:`Scenario`.

    Raises
    ------
    ScenarioError
        Naming the key and value for: unknown keys, missing keys, NaN or infinite numbers, bad
        polygons (non-convex, self-intersecting, unbounded), unknown or duplicate robot ids, starts or
        goals outside the arena or inside an obstacle inflated by the robot radius, robots closer than
        ``d_min`` at the start or at the goal, and ``d_min`` below two robot radii.
    """
    if not isinstance(data, Mapping):
        raise ScenarioError(f"a scenario must be a mapping, got {type(data).__name__}")
    check_keys(data, _TOP_KEYS, "scenario")
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"name must be a non-empty string, got {name!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError(f"description must be a string, got {description!r}")
    if "arena" not in data:
        raise ScenarioError("scenario is missing 'arena' ({x: [min, max], y: [min, max]})")
    arena = _parse_arena(data["arena"])
    raw_robots = data.get("robots")
    if not isinstance(raw_robots, list) or not raw_robots:
        raise ScenarioError(f"robots must be a non-empty list, got {raw_robots!r}")
    robots = [_parse_robot(r, f"robots[{i}]") for i, r in enumerate(raw_robots)]
    seen: set[str] = set()
    for i, r in enumerate(robots):
        if r["id"] in seen:
            raise ScenarioError(f"robots[{i}].id {r['id']!r} is a duplicate")
        seen.add(r["id"])
    raw_obs = data.get("obstacles", []) or []
    if not isinstance(raw_obs, list):
        raise ScenarioError(f"obstacles must be a list, got {raw_obs!r}")
    obstacles = tuple(_parse_obstacle(o, f"obstacles[{i}]") for i, o in enumerate(raw_obs))
    motion = tuple(_parse_motion(o, f"obstacles[{i}]") for i, o in enumerate(raw_obs))
    if all(m == ObstacleMotion() for m in motion):
        motion = ()
    names = tuple(str(o.get("name", f"obstacle {i}")) for i, o in enumerate(raw_obs))
    radii = sorted((r["radius"] for r in robots), reverse=True)
    d_min_default = 2.0 * radii[0] * 1.25
    d_min = as_float(data.get("d_min", d_min_default), "d_min", gt=0.0)
    if len(robots) > 1 and d_min < radii[0] + radii[1] - 1e-12:
        raise ScenarioError(
            f"d_min {d_min} m is below two robot radii ({radii[0]} + {radii[1]} = {radii[0] + radii[1]} m): "
            "robot bodies could overlap"
        )
    formation, new_goals = _parse_formation(data.get("formation"), robots, "formation", obstacles, arena)
    for r in robots:
        if r["goal"] is None:
            r["goal"] = new_goals[r["id"]]
    weights = from_mapping(Weights, data.get("weights"), "weights")
    limits = from_mapping(Limits, data.get("limits"), "limits")
    planner = from_mapping(PlannerSettings, data.get("planner"), "planner")
    sim = from_mapping(SimSettings, data.get("sim"), "sim")
    robot_objs = tuple(Robot(r["id"], r["radius"], r["start"], r["goal"]) for r in robots)
    scen = Scenario(
        name=name,
        arena=arena,
        robots=robot_objs,
        obstacles=obstacles,
        formation=formation,
        weights=weights,
        limits=limits,
        d_min=d_min,
        planner=planner,
        sim=sim,
        description=description,
        obstacle_motion=motion,
        obstacle_names=names,
    )
    for i, rob in enumerate(robot_objs):
        _check_point(scen, rob.start[:2], rob.radius, f"robots[{i}].start")
        _check_point(scen, rob.goal, rob.radius, f"robots[{i}].goal")
    _check_spread(scen, scen.starts[:, :2], "start")
    _check_spread(scen, scen.goals, "goal")
    return scen


def point_problem(scen: Scenario, p: Sequence[float], radius: float) -> str | None:
    """Why a robot of ``radius`` cannot stand at ``p``, or None when it can."""
    if not all(math.isfinite(float(v)) for v in p):
        return f"position {list(p)} is not finite"
    if not scen.arena.contains(p, radius):
        a = scen.arena
        return (
            f"position ({p[0]:.3f}, {p[1]:.3f}) puts a robot of radius {radius} m outside the arena "
            f"x [{a.x_min}, {a.x_max}], y [{a.y_min}, {a.y_max}]"
        )
    for k, poly in enumerate(scen.obstacles):
        if scen.dynamic and (scen.motion(k).moving or not scen.motion(k).exists(0.0)):
            continue  # a moving obstacle, or one that appears later, may cross any point (planners cope)
        sd = float(signed_distance(np.array([p[:2]]), poly)[0])
        if sd < radius:
            return (
                f"position ({p[0]:.3f}, {p[1]:.3f}) is inside obstacle {k} inflated by the robot radius "
                f"{radius} m (distance to the obstacle {sd:.3f} m)"
            )
    return None


def _check_point(scen: Scenario, p: Sequence[float], radius: float, where: str) -> None:
    why = point_problem(scen, p, radius)
    if why is not None:
        raise ScenarioError(f"{where}: {why}")


def _check_spread(scen: Scenario, pts: FloatArray, what: str) -> None:
    ids = scen.ids
    for i in range(len(pts)):
        for j in range(i + 1, len(pts)):
            d = float(np.linalg.norm(pts[i] - pts[j]))
            if d < scen.d_min - 1e-9:
                raise ScenarioError(
                    f"robots {ids[i]!r} and {ids[j]!r} {what}s are {d:.3f} m apart, "
                    f"closer than d_min {scen.d_min} m"
                )


def validate_goals(scen: Scenario, goals: Mapping[str, Sequence[float]]) -> None:
    """Check goals for (some of) the scenario's robots.

    Raises
    ------
    ScenarioError
        For unknown robot ids, non-finite values, goals outside the arena or inside an inflated
        obstacle, or two goals closer than ``d_min`` (the other robots keep their current goals).
    """
    ids = scen.ids
    for rid, g in goals.items():
        if rid not in ids:
            raise ScenarioError(f"goal for unknown robot {rid!r}; robots are {list(ids)}")
        if len(g) < 2:
            raise ScenarioError(f"goal for {rid!r} must be [x, y], got {list(g)!r}")
        why = point_problem(scen, (float(g[0]), float(g[1])), scen.robot(rid).radius)
        if why is not None:
            raise ScenarioError(f"goal for {rid!r}: {why}")
    merged = np.array([goals[r.id][:2] if r.id in goals else r.goal for r in scen.robots], dtype=float)
    _check_spread(scen, merged, "goal")


def deterministic_scenario(scen: Scenario) -> Scenario:
    """``scen`` with both planners in deterministic mode: work limits (HiGHS node and LP iteration
    limits, fixed local-search and AL/ILQ budgets) instead of wall-clock limits, so the same scenario
    gives the same trajectory on any machine (``formation-sim --deterministic``, the tests)."""
    pl = scen.planner
    return replace(
        scen,
        planner=replace(
            pl,
            milp=replace(pl.milp, deterministic=True),
            ccilq=replace(pl.ccilq, deterministic=True),
        ),
    )
