"""People and foreign robots seen by the camera, as moving discs for the planner (pure: no ROS).

``robots.yaml`` may list markers of ``kind: obstacle`` with a ``radius``
(:mod:`overhead_tracker.config`). The tracker finds them like the robots' markers
(:attr:`overhead_tracker.tracker.FrameResult.obstacles`); :class:`ObstacleTracker` runs one
constant-velocity Kalman filter per marker (:class:`overhead_tracker.kalman.ConstantVelocityFilter`,
settings :class:`overhead_tracker.settings.ObstacleFilterSettings`) on their floor positions and gives
each as a :class:`TrackedObstacle`: where it is at the frame's capture time, its velocity, its radius.
The tracker node publishes them on ``/formation/obstacles`` (one ``CYLINDER`` marker per obstacle, ns
:data:`OBSTACLE_NS`, id = marker id, the velocity in ``text``, ``lifetime`` the settings'), so an
obstacle that leaves the view is dropped by the planner ``lifetime_s`` after it was last seen.

Entry points: :class:`ObstacleTracker`, :func:`obstacle_updates`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from formation_msgs_py.obstacles import MAX_SPEED_MPS, ObstacleAction, ObstacleUpdate, disc_vertices

from .config import RobotsConfig
from .kalman import ConstantVelocityFilter
from .settings import ObstacleFilterSettings

#: Namespace of the tracker's obstacles on ``/formation/obstacles``.
OBSTACLE_NS = "tracker"


@dataclass(frozen=True)
class TrackedObstacle:
    """One obstacle marker's filtered state at ``stamp_ns`` (m, m/s, ns)."""

    name: str
    marker_id: int
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float
    radius_m: float
    stamp_ns: int
    sightings: int


class ObstacleTracker:
    """A Kalman filter per obstacle marker of ``robots`` (see the module docstring)."""

    def __init__(self, robots: RobotsConfig, settings: ObstacleFilterSettings | None = None) -> None:
        self.settings = settings or ObstacleFilterSettings()
        self.markers = {m.robot_id: m for m in robots.obstacles}
        self.filters: dict[str, ConstantVelocityFilter] = {}
        self._last_ns: dict[str, int] = {}

    def update(self, stamp_ns: int, seen: Mapping[str, tuple[float, float]]) -> list[TrackedObstacle]:
        """The obstacles seen in a frame captured at ``stamp_ns``, by name with their floor positions
        (m): each one's filtered state then. A marker unseen for ``lifetime_s`` starts afresh when it
        comes back (its old velocity says nothing any more)."""
        s = self.settings
        life_ns = int(s.lifetime_s * 1e9)
        for name in list(self.filters):
            if stamp_ns - self._last_ns[name] > life_ns:
                del self.filters[name]
                del self._last_ns[name]
        out = []
        for name, (x, y) in sorted(seen.items()):
            m = self.markers.get(name)
            if m is None:
                continue
            f = self.filters.get(name)
            if f is None or stamp_ns < self._last_ns[name]:
                f = ConstantVelocityFilter(s.acceleration_noise_mps2, s.position_noise_m, s.initial_speed_m_s)
                self.filters[name] = f
            f.update(stamp_ns * 1e-9, (x, y))
            self._last_ns[name] = stamp_ns
            p, v = f.position, f.velocity
            out.append(
                TrackedObstacle(
                    name,
                    m.marker_id,
                    float(p[0]),
                    float(p[1]),
                    float(v[0]),
                    float(v[1]),
                    m.radius_m,
                    stamp_ns,
                    f.updates,
                )
            )
        return out


def _capped(vx: float, vy: float) -> tuple[float, float]:
    """The velocity with its speed capped at what the planner accepts (a detection jump must not make
    the planner refuse, and so forget, the obstacle)."""
    speed = math.hypot(vx, vy)
    if speed <= MAX_SPEED_MPS:
        return vx, vy
    k = MAX_SPEED_MPS / speed * (1 - 1e-9)
    return vx * k, vy * k


def obstacle_updates(tracked: list[TrackedObstacle], lifetime_s: float) -> list[ObstacleUpdate]:
    """The ``/formation/obstacles`` markers of ``tracked``: a disc each, stamped at capture, moving at
    its filtered velocity, kept by the planner ``lifetime_s`` unless re-sent."""
    return [
        ObstacleUpdate(
            ObstacleAction.ADD,
            OBSTACLE_NS,
            o.marker_id,
            disc_vertices(o.x_m, o.y_m, o.radius_m),
            _capped(o.vx_mps, o.vy_mps),
            o.stamp_ns,
            lifetime_s,
            o.name,
            (o.x_m, o.y_m, o.radius_m),
        )
        for o in tracked
    ]
