"""Arena (floor markers) and robot (marker) layouts, loaded from YAML and validated.

Conventions
-----------
World frame ``world``: metres on the floor, x along the arena's long side, z up, the floor at z = 0.
A marker lying flat and facing up has its own frame with z up, x from its left edge to its right edge
and y from its bottom edge to its top edge, as the marker is printed (``cv2.aruco.generateImageMarker``
draws the top edge at the top). Its corners in ArUco order (top-left, top-right, bottom-right,
bottom-left) are therefore at ``(-s/2, +s/2)``, ``(+s/2, +s/2)``, ``(+s/2, -s/2)``, ``(-s/2, -s/2)`` for a
side ``s``. A floor marker's x axis is the world x axis; a robot marker's x axis is the robot heading.

Files
-----
``arena.yaml``::

    aruco_dictionary: DICT_4X4_50        # a cv2.aruco predefined dictionary name
    extent: {x: [-3.5, 3.5], y: [-1.5, 1.5]}   # optional: the floor's extent, m (renderer, bench)
    floor_markers:                       # marker id: centre on the floor (m), side (m)
      40: {center: [-3.25, -1.3], size: 0.15}

``robots.yaml``::

    robots:                              # robot id: its marker; marker x axis = robot heading
      jetbot1: {marker_id: 1, marker_size: 0.08, marker_height: 0.10}   # m, m (above the floor)
      person1: {kind: obstacle, marker_id: 20, marker_size: 0.15, marker_height: 1.0, radius: 0.3}

A marker of ``kind: obstacle`` (default ``kind: robot``) is carried by something the planner must keep
clear of but does not control: a person, a robot that is not ours. It needs ``radius`` (m, the disc
the planner keeps clear of, around the marker's centre); its floor position and its velocity
(constant-velocity Kalman filter) go to the planner as a moving disc on ``/formation/obstacles``. Its
name is not a robot id: no ``/<name>/pose`` topic.

Entry points
------------
:func:`load_arena`, :func:`load_robots`, :func:`arena_from_mapping`, :func:`robots_from_mapping`
    Parse and validate the two files.
:func:`check_layout`
    Cross-check an arena and a robot layout (distinct marker ids, ids inside the dictionary).
:func:`marker_corners_local`
    The four corners of a marker in its own frame, in ArUco order.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validate import as_float, as_int, as_mapping, as_str, as_vector, check_keys, load_yaml
from .exceptions import ConfigError

#: Number of markers of each predefined ArUco dictionary family, by name suffix (``DICT_4X4_50`` -> 50).
_SPECIAL_DICT_SIZES = {
    "DICT_ARUCO_ORIGINAL": 1024,
    "DICT_APRILTAG_16H5": 30,
    "DICT_APRILTAG_25H9": 35,
    "DICT_APRILTAG_36H10": 2320,
    "DICT_APRILTAG_36H11": 587,
    "DICT_ARUCO_MIP_36H12": 250,
}
_DICT_RE = re.compile(r"^DICT_(\d)X(\d)_(\d+)$")


def dictionary_size(name: str, where: str = "aruco_dictionary") -> int:
    """Number of marker ids of the predefined ArUco dictionary ``name``.

    Raises
    ------
    ConfigError
        If ``name`` is not a predefined dictionary, listing the valid names.
    """
    key = name.upper()
    m = _DICT_RE.match(key)
    if m:
        bits, bits2, count = int(m.group(1)), int(m.group(2)), int(m.group(3))
        if bits == bits2 and 4 <= bits <= 7 and count in (50, 100, 250, 1000):
            return count
    if key in _SPECIAL_DICT_SIZES:
        return _SPECIAL_DICT_SIZES[key]
    valid = [f"DICT_{b}X{b}_{n}" for b in range(4, 8) for n in (50, 100, 250, 1000)] + list(
        _SPECIAL_DICT_SIZES
    )
    raise ConfigError(f"{where}: unknown ArUco dictionary {name!r}; use one of {valid}")


def marker_corners_local(size_m: float) -> NDArray[np.float64]:
    """Corners of a marker of side ``size_m`` in its own frame, ArUco order.

    Returns
    -------
    ndarray, shape (4, 2), m
        Top-left, top-right, bottom-right, bottom-left:
        ``(-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2)``.
    """
    h = 0.5 * size_m
    return np.array([[-h, h], [h, h], [h, -h], [-h, -h]], dtype=np.float64)


@dataclass(frozen=True)
class FloorMarker:
    """A marker fixed flat on the floor, its x axis along world x.

    Attributes
    ----------
    marker_id : int
        ArUco id.
    center_m : tuple of 2 floats
        Centre on the floor, m (world x, y).
    size_m : float
        Side of the black square, m.
    """

    marker_id: int
    center_m: tuple[float, float]
    size_m: float

    def corners_world(self) -> NDArray[np.float64]:
        """Corners in the world frame, ArUco order, shape (4, 3), m (z = 0)."""
        xy = marker_corners_local(self.size_m) + np.asarray(self.center_m)
        return np.column_stack([xy, np.zeros(4)])


@dataclass(frozen=True)
class ArenaConfig:
    """The floor: the ArUco dictionary in use, the fixed floor markers and the floor's extent.

    Attributes
    ----------
    dictionary : str
        Predefined dictionary name, e.g. ``DICT_4X4_50``.
    floor_markers : tuple of FloorMarker
        Sorted by marker id.
    extent_m : tuple ((x_min, x_max), (y_min, y_max)) or None
        The floor's extent, m; None when not given.
    """

    dictionary: str
    floor_markers: tuple[FloorMarker, ...]
    extent_m: tuple[tuple[float, float], tuple[float, float]] | None = None

    def floor_marker(self, marker_id: int) -> FloorMarker | None:
        """The floor marker with this id, or None."""
        for m in self.floor_markers:
            if m.marker_id == marker_id:
                return m
        return None

    @property
    def floor_ids(self) -> frozenset[int]:
        return frozenset(m.marker_id for m in self.floor_markers)

    def with_floor_markers(self, ids: set[int] | frozenset[int]) -> ArenaConfig:
        """A copy keeping only the floor markers whose id is in ``ids`` (tests, partial views)."""
        return ArenaConfig(
            self.dictionary, tuple(m for m in self.floor_markers if m.marker_id in ids), self.extent_m
        )


@dataclass(frozen=True)
class RobotMarker:
    """The marker on top of one robot.

    Attributes
    ----------
    robot_id : str
        Robot id; its topics are ``/<robot_id>/...``.
    marker_id : int
        ArUco id.
    marker_size_m : float
        Side of the black square, m.
    marker_height_m : float
        Height of the marker's face above the floor, m.
    kind : str
        ``robot`` (one of ours: its pose is published) or ``obstacle`` (a person, a foreign robot: a
        moving disc for the planner).
    radius_m : float
        Radius of the disc an ``obstacle`` marker stands for, m (0 for robots).
    """

    robot_id: str
    marker_id: int
    marker_size_m: float
    marker_height_m: float
    kind: str = "robot"
    radius_m: float = 0.0

    @property
    def is_obstacle(self) -> bool:
        return self.kind == "obstacle"


@dataclass(frozen=True)
class RobotsConfig:
    """All robots, sorted by robot id, and the ``obstacle`` markers, sorted by name."""

    robots: tuple[RobotMarker, ...]
    obstacles: tuple[RobotMarker, ...] = ()

    @property
    def ids(self) -> tuple[str, ...]:
        """The robots' ids (not the obstacle markers')."""
        return tuple(r.robot_id for r in self.robots)

    @property
    def markers(self) -> tuple[RobotMarker, ...]:
        """Robots and obstacle markers."""
        return self.robots + self.obstacles

    def robot(self, robot_id: str) -> RobotMarker:
        """The robot (or obstacle marker) with this id (KeyError if unknown)."""
        for r in self.markers:
            if r.robot_id == robot_id:
                return r
        raise KeyError(robot_id)

    def by_marker(self) -> dict[int, RobotMarker]:
        """Robots keyed by marker id."""
        return {r.marker_id: r for r in self.robots}

    def obstacles_by_marker(self) -> dict[int, RobotMarker]:
        """Obstacle markers keyed by marker id."""
        return {r.marker_id: r for r in self.obstacles}

    def subset(self, robot_ids: list[str] | tuple[str, ...], where: str = "robots") -> RobotsConfig:
        """The robots named in ``robot_ids`` (in robots.yaml order).

        Raises
        ------
        ConfigError
            If an id is not in this layout.
        """
        unknown = [r for r in robot_ids if r not in self.ids]
        if unknown:
            raise ConfigError(
                f"{where}: robot id(s) {unknown} are not in robots.yaml (known: {list(self.ids)})"
            )
        return RobotsConfig(tuple(r for r in self.robots if r.robot_id in robot_ids), self.obstacles)


_ROBOT_ID_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def _marker_id(key: Any, where: str) -> int:
    if isinstance(key, str) and key.strip().isdigit():
        key = int(key)
    return as_int(key, where, ge=0)


def arena_from_mapping(data: Mapping[str, Any], where: str = "arena.yaml") -> ArenaConfig:
    """Validate an ``arena.yaml`` mapping (layout in the module docstring).

    Raises
    ------
    ConfigError
        Unknown dictionary, duplicate or out-of-range marker ids, non-positive sizes, NaN, unknown keys.
    """
    check_keys(data, {"aruco_dictionary", "floor_markers", "extent"}, where, required=("aruco_dictionary",))
    dictionary = as_str(data["aruco_dictionary"], f"{where}: aruco_dictionary")
    n_ids = dictionary_size(dictionary, f"{where}: aruco_dictionary")
    markers: list[FloorMarker] = []
    raw = data.get("floor_markers") or {}
    for key, spec in as_mapping(raw, f"{where}: floor_markers").items():
        w = f"{where}: floor_markers.{key}"
        mid = _marker_id(key, f"{where}: floor_markers key {key!r}")
        if mid >= n_ids:
            raise ConfigError(f"{w}: marker id {mid} is outside {dictionary} (ids 0..{n_ids - 1})")
        if any(m.marker_id == mid for m in markers):
            raise ConfigError(f"{w}: marker id {mid} appears twice in floor_markers")
        spec = as_mapping(spec, w)
        check_keys(spec, {"center", "size"}, w, required=("center", "size"))
        cx, cy = as_vector(spec["center"], f"{w}.center", 2)
        size = as_float(spec["size"], f"{w}.size", gt=0.0)
        markers.append(FloorMarker(mid, (cx, cy), size))
    extent = None
    if data.get("extent") is not None:
        e = as_mapping(data["extent"], f"{where}: extent")
        check_keys(e, {"x", "y"}, f"{where}: extent", required=("x", "y"))
        x0, x1 = as_vector(e["x"], f"{where}: extent.x", 2)
        y0, y1 = as_vector(e["y"], f"{where}: extent.y", 2)
        if not (x0 < x1 and y0 < y1):
            raise ConfigError(f"{where}: extent must have x[0] < x[1] and y[0] < y[1], got {dict(e)!r}")
        extent = ((x0, x1), (y0, y1))
    return ArenaConfig(dictionary.upper(), tuple(sorted(markers, key=lambda m: m.marker_id)), extent)


def robots_from_mapping(data: Mapping[str, Any], where: str = "robots.yaml") -> RobotsConfig:
    """Validate a ``robots.yaml`` mapping (layout in the module docstring).

    Raises
    ------
    ConfigError
        Bad robot ids, duplicate marker ids, non-positive sizes, negative heights, NaN, unknown keys,
        an unknown ``kind``, an obstacle marker without a positive ``radius`` (or a robot with one).
    """
    check_keys(data, {"robots"}, where, required=("robots",))
    robots: list[RobotMarker] = []
    raw = as_mapping(data["robots"], f"{where}: robots")
    if not raw:
        raise ConfigError(f"{where}: robots must list at least one robot")
    for rid, spec in raw.items():
        w = f"{where}: robots.{rid}"
        if not isinstance(rid, str) or not _ROBOT_ID_RE.match(rid):
            raise ConfigError(
                f"{w}: robot id must be a ROS name (letter, then letters, digits, _), got {rid!r}"
            )
        spec = as_mapping(spec, w)
        check_keys(
            spec,
            {"marker_id", "marker_size", "marker_height", "kind", "radius"},
            w,
            required=("marker_id", "marker_size", "marker_height"),
        )
        mid = as_int(spec["marker_id"], f"{w}.marker_id", ge=0)
        other = next((r for r in robots if r.marker_id == mid), None)
        if other is not None:
            raise ConfigError(f"{w}.marker_id: marker id {mid} is also the marker of {other.robot_id}")
        kind = as_str(spec.get("kind", "robot"), f"{w}.kind")
        if kind not in ("robot", "obstacle"):
            raise ConfigError(f"{w}.kind must be 'robot' or 'obstacle', got {kind!r}")
        radius = 0.0
        if kind == "obstacle":
            if "radius" not in spec:
                raise ConfigError(f"{w}: an obstacle marker needs 'radius' (m: the disc to keep clear of)")
            radius = as_float(spec["radius"], f"{w}.radius", gt=0.0)
            if radius > 5.0:
                raise ConfigError(f"{w}.radius must be at most 5 m, got {radius:g}")
        elif "radius" in spec:
            raise ConfigError(f"{w}: 'radius' belongs to a marker of kind obstacle (robots are planned)")
        robots.append(
            RobotMarker(
                rid,
                mid,
                as_float(spec["marker_size"], f"{w}.marker_size", gt=0.0),
                as_float(spec["marker_height"], f"{w}.marker_height", ge=0.0),
                kind,
                radius,
            )
        )
    ours = tuple(sorted((r for r in robots if not r.is_obstacle), key=lambda r: r.robot_id))
    if not ours:
        raise ConfigError(f"{where}: robots must list at least one robot of kind robot")
    others = tuple(sorted((r for r in robots if r.is_obstacle), key=lambda r: r.robot_id))
    return RobotsConfig(ours, others)


def check_layout(arena: ArenaConfig, robots: RobotsConfig) -> None:
    """Check that robot marker ids are inside the arena's dictionary and distinct from floor ids.

    Raises
    ------
    ConfigError
        Naming the robot and the marker id.
    """
    n_ids = dictionary_size(arena.dictionary)
    floor = arena.floor_ids
    for r in robots.markers:
        if r.marker_id >= n_ids:
            raise ConfigError(
                f"robots.{r.robot_id}.marker_id: marker id {r.marker_id} is outside {arena.dictionary} "
                f"(ids 0..{n_ids - 1})"
            )
        if r.marker_id in floor:
            raise ConfigError(
                f"robots.{r.robot_id}.marker_id: marker id {r.marker_id} is also a floor marker in arena.yaml"
            )


def load_arena(path: str | Path) -> ArenaConfig:
    """Read and validate ``arena.yaml``."""
    return arena_from_mapping(load_yaml(path), str(path))


def load_robots(path: str | Path) -> RobotsConfig:
    """Read and validate ``robots.yaml``."""
    return robots_from_mapping(load_yaml(path), str(path))
