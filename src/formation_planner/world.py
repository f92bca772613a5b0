"""The obstacles as the planners see them at a time: polygons that may move and appear.

A scenario file's obstacle may carry ``velocity: [vx, vy]`` (m/s, constant: the polygon translates
with time) and ``appears: t`` / ``disappears: t`` (s, the scenario's clock); at run time the planner
node builds the same from the obstacle topic (``/formation/obstacles``), the tracker's obstacle markers
and the robots it found uncontrolled.

Entry points
------------
:class:`World`
    Polygons at a reference time and their velocities; :meth:`World.at` moves them to another time,
    :meth:`World.shifts` gives their displacements at plan times.
:class:`ObstacleMotion`
    How one scenario obstacle moves and when it exists.
:func:`disc_polygon`
    A regular polygon circumscribing a disc (a person, a robot that stopped obeying, as an obstacle).

Prediction: constant velocity from the newest observation. Its error grows with the prediction time,
so the planners keep ``prediction_margin_rate`` (m/s) times the prediction time extra from a moving
obstacle (:class:`~formation_planner.settings.RecedingSettings`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .geometry import ConvexPolygon

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ObstacleMotion:
    """How a scenario obstacle moves and when it is there.

    Attributes
    ----------
    velocity : tuple of 2 floats
        Constant velocity, m/s (the polygon of the file is its position at time 0).
    appears, disappears : float
        The obstacle exists for ``appears <= t < disappears``, s (the scenario's clock).
    """

    velocity: tuple[float, float] = (0.0, 0.0)
    appears: float = 0.0
    disappears: float = math.inf

    @property
    def moving(self) -> bool:
        return self.velocity != (0.0, 0.0)

    def exists(self, t: float) -> bool:
        return self.appears <= t < self.disappears


@dataclass(frozen=True, eq=False)
class World:
    """Obstacles at time ``t_ref`` and their constant velocities.

    Attributes
    ----------
    polygons : tuple of ConvexPolygon
        The obstacles where they are at ``t_ref``.
    velocities : ndarray, shape (P, 2)
        Their velocities, m/s.
    t_ref : float
        Time of the positions, s (the planner's clock).
    names : tuple of str
        A name per obstacle (for messages).
    """

    polygons: tuple[ConvexPolygon, ...]
    velocities: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    t_ref: float = 0.0
    names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        v = np.asarray(self.velocities, dtype=float).reshape(-1, 2)
        if len(v) == 0 and self.polygons:
            v = np.zeros((len(self.polygons), 2))
        if len(v) != len(self.polygons):
            raise ValueError(f"{len(self.polygons)} obstacles but {len(v)} velocities")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"obstacle velocities must be finite, got {v.tolist()}")
        object.__setattr__(self, "velocities", v)
        if len(self.names) != len(self.polygons):
            object.__setattr__(self, "names", tuple(f"obstacle {k}" for k in range(len(self.polygons))))

    @staticmethod
    def static(polygons: tuple[ConvexPolygon, ...] | list[ConvexPolygon]) -> World:
        return World(tuple(polygons))

    def __len__(self) -> int:
        return len(self.polygons)

    @property
    def moving(self) -> bool:
        """Whether any obstacle moves."""
        return bool(np.any(self.velocities != 0.0))

    @property
    def moving_mask(self) -> NDArray[np.bool_]:
        return np.asarray(np.any(self.velocities != 0.0, axis=1))

    def at(self, t: float) -> World:
        """The same obstacles moved to time ``t`` (s)."""
        if not self.moving or t == self.t_ref:
            return World(self.polygons, self.velocities, float(t), self.names)
        dt = float(t) - self.t_ref
        polys = tuple(
            p.translated(dt * v) if np.any(v != 0.0) else p
            for p, v in zip(self.polygons, self.velocities, strict=True)
        )
        return World(polys, self.velocities, float(t), self.names)

    def shifts(self, times: ArrayLike) -> FloatArray:
        """Displacement of every obstacle at ``times`` (K,) after ``t_ref``: (K, P, 2), m."""
        tau = np.asarray(times, dtype=float).reshape(-1) - self.t_ref
        return np.asarray(tau[:, None, None] * self.velocities[None, :, :])

    def with_obstacles(
        self, polygons: tuple[ConvexPolygon, ...], velocities: ArrayLike, names: tuple[str, ...]
    ) -> World:
        """This world plus more obstacles (given at ``t_ref``)."""
        v = np.asarray(velocities, dtype=float).reshape(-1, 2)
        return World(
            self.polygons + tuple(polygons),
            np.concatenate([self.velocities, v], axis=0),
            self.t_ref,
            self.names + tuple(names),
        )


def disc_polygon(centre: ArrayLike, radius: float, sides: int = 8) -> ConvexPolygon:
    """A regular ``sides``-gon that contains the disc of ``radius`` (m) around ``centre``."""
    c = np.asarray(centre, dtype=float).reshape(2)
    r = float(radius) / math.cos(math.pi / sides)
    a = 2 * math.pi * np.arange(sides) / sides + math.pi / sides
    return ConvexPolygon.from_vertices(c + r * np.stack([np.cos(a), np.sin(a)], axis=1))
