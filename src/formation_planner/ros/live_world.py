"""The planner node's world (pure, no ROS): the scenario file's static obstacles plus the live ones.

Live obstacles arrive on ``/formation/obstacles`` (:mod:`formation_msgs_py.obstacles`: the tracker's
people and foreign robots, the simulator's moving obstacles, ``formation-obstacle``). The node's
callback converts a message (:func:`formation_msgs_py.convert.obstacles_from_msg`) and hands the
checked updates to :meth:`LiveWorld.apply` under its lock (microseconds: a dictionary update); the
replan thread asks :meth:`LiveWorld.world` for a :class:`~formation_planner.world.World` when
:attr:`LiveWorld.revision` changed and gives it to the planner (``set_world``), so a change is used
from the next replan.

Which obstacles of the scenario file count: the static ones (no ``velocity``, there from the start,
never gone). Moving and appearing ones live on the scenario's own clock, which only the simulator
knows (``formation-sim-node`` publishes them on the topic as it moves them).

Entry points
------------
:class:`LiveWorld`
    ``apply(updates, errors, now)``, ``expire(now)``, ``world(t)``, ``overlapping(poses, radii, t)``,
    ``status(...)``.
:class:`LiveObstacle`
    One live obstacle.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from formation_msgs_py.obstacles import ObstacleAction, ObstacleError, ObstacleUpdate

from ..exceptions import GeometryError
from ..geometry import ConvexPolygon, signed_distance
from ..scenario import Scenario
from ..world import World

FloatArray = NDArray[np.float64]

#: An obstacle stamped further than this ahead of the planner's clock is refused (clocks not
#: synchronised: its predicted motion would be wrong), s.
FUTURE_TOLERANCE_S = 1.0


@dataclass(frozen=True, eq=False)
class LiveObstacle:
    """A live obstacle: its polygon at ``stamp`` (s, planner's clock), velocity, expiry."""

    name: str
    polygon: ConvexPolygon
    velocity: tuple[float, float]
    stamp: float
    expires: float  # planner's clock, s (inf: until deleted)
    label: str = ""
    received: float = 0.0

    def at(self, t: float) -> ConvexPolygon:
        if self.velocity == (0.0, 0.0) or t == self.stamp:
            return self.polygon
        return self.polygon.translated((t - self.stamp) * np.asarray(self.velocity))


#: Two descriptions of an obstacle closer than this are the same (a re-sent one), m.
SAME_TOL_M = 1e-6


def _same_motion(old: LiveObstacle, poly: ConvexPolygon, velocity: tuple[float, float], stamp: float) -> bool:
    """Whether ``poly`` at ``stamp`` moving at ``velocity`` is where ``old`` predicts it (a refresh)."""
    if old.velocity != velocity or len(old.polygon.vertices) != len(poly.vertices):
        return False
    return bool(np.max(np.abs(old.at(stamp).vertices - poly.vertices)) <= SAME_TOL_M)


def static_part(scenario: Scenario) -> tuple[tuple[ConvexPolygon, ...], tuple[str, ...]]:
    """The scenario file's obstacles that never move, appear or disappear, with their names
    (:meth:`~formation_planner.scenario.Scenario.static_world`)."""
    w = scenario.static_world()
    return w.polygons, w.names


class LiveWorld:
    """Static obstacles of a scenario plus the live ones received (see the module docstring)."""

    def __init__(self, scenario: Scenario) -> None:
        self.static, self.static_names = static_part(scenario)
        self.skipped_from_file = len(scenario.obstacles) - len(self.static)
        self.live: dict[str, LiveObstacle] = {}
        self.revision = 0  # bumped on every change of the obstacles
        self.updates = 0  # updates applied
        self.rejected = 0  # markers refused
        self.last_rejection: dict[str, Any] | None = None
        self.last_change: dict[str, Any] | None = None

    # -- inputs -----------------------------------------------------------------------------------------

    def _reject(self, err: ObstacleError, now: float) -> None:
        self.rejected += 1
        self.last_rejection = {"name": err.name, "reason": str(err)[:300], "at": round(now, 6)}

    def apply(
        self, updates: Sequence[ObstacleUpdate], errors: Sequence[ObstacleError], now: float
    ) -> list[str]:
        """Apply the checked updates of one message received at ``now`` (s) and record the refused
        markers. Returns one line per change (for the log)."""
        for e in errors:
            self._reject(e, now)
        lines: list[str] = []
        for u in updates:
            if u.action is ObstacleAction.DELETEALL:
                gone = [k for k in self.live if not u.ns or k.rsplit("/", 1)[0] == u.ns]
                for k in gone:
                    del self.live[k]
                if gone:
                    lines.append(f"removed {len(gone)} obstacle(s) of {u.ns or 'every namespace'}")
                self._changed("deleteall", u.ns or "*", now)
                continue
            if u.action is ObstacleAction.DELETE:
                if self.live.pop(u.name, None) is not None:
                    lines.append(f"removed obstacle {u.name}")
                    self._changed("delete", u.name, now)
                continue
            stamp = u.stamp_ns * 1e-9 if u.stamp_ns > 0 else now
            if stamp > now + FUTURE_TOLERANCE_S:
                self._reject(
                    ObstacleError(
                        f"stamped {stamp - now:.2f} s in the future of the planner's clock (more than "
                        f"{FUTURE_TOLERANCE_S:g} s: are the clocks synchronised?)",
                        u.name,
                    ),
                    now,
                )
                continue
            expires = stamp + u.lifetime_s if u.lifetime_s > 0 else math.inf
            if expires <= now:
                self._reject(
                    ObstacleError(f"already expired (stamp + lifetime {u.lifetime_s:g} s is past)", u.name),
                    now,
                )
                continue
            try:
                poly = ConvexPolygon.from_vertices(np.asarray(u.vertices, dtype=float))
            except GeometryError as ex:  # checked already; the planner's own check has the last word
                self._reject(ObstacleError(str(ex), u.name), now)
                continue
            old = self.live.get(u.name)
            self.live[u.name] = LiveObstacle(u.name, poly, u.velocity, stamp, expires, u.label, now)
            self.updates += 1
            if old is not None and _same_motion(old, poly, u.velocity, stamp):
                continue  # a refresh (the publisher re-sends it as it goes): the world is the same
            if old is None:
                v = f", moving at ({u.velocity[0]:.2f}, {u.velocity[1]:.2f}) m/s" if u.moving else ""
                lines.append(f"added obstacle {u.name}{v}")
            self._changed("add" if old is None else "update", u.name, now)
        return lines

    def _changed(self, action: str, name: str, now: float) -> None:
        self.revision += 1
        self.last_change = {"action": action, "name": name, "at": round(now, 6)}

    def expire(self, now: float) -> list[str]:
        """Drop the obstacles whose lifetime ran out by ``now``; returns their names."""
        gone = [k for k, o in self.live.items() if o.expires <= now]
        for k in gone:
            del self.live[k]
            self._changed("expired", k, now)
        return gone

    # -- outputs ----------------------------------------------------------------------------------------

    def world(self, t: float) -> World:
        """Every obstacle where it is at ``t`` (s, planner's clock), static ones first."""
        live = sorted(self.live.values(), key=lambda o: o.name)
        polys = self.static + tuple(o.at(t) for o in live)
        vel = np.array([[0.0, 0.0]] * len(self.static) + [list(o.velocity) for o in live]).reshape(-1, 2)
        names = self.static_names + tuple(o.name for o in live)
        return World(polys, vel, float(t), names)

    def overlapping(
        self, ids: Sequence[str], positions: FloatArray, radii: FloatArray, t: float
    ) -> dict[str, str]:
        """``{robot: obstacle}`` for every robot whose body (``radii``, m) overlaps an obstacle at ``t``
        (the deepest one), from ``positions`` (R, 2)."""
        w = self.world(t)
        out: dict[str, str] = {}
        if not len(w) or not len(ids):
            return out
        d = np.stack([signed_distance(positions, p) for p in w.polygons], axis=1) - np.asarray(radii)[:, None]
        for r, rid in enumerate(ids):
            k = int(np.argmin(d[r]))
            if d[r, k] < 0.0:
                out[rid] = w.names[k]
        return out

    def status(self, t: float, overlapping: dict[str, str]) -> dict[str, Any]:
        """The ``world`` block of ``/formation/status`` at ``t``."""
        live = {
            k: {
                "velocity": [round(o.velocity[0], 4), round(o.velocity[1], 4)],
                "centre": [round(float(v), 4) for v in o.at(t).vertices.mean(axis=0)],
                "stamp": round(o.stamp, 6),
                **({"label": o.label} if o.label else {}),
            }
            for k, o in sorted(self.live.items())
        }
        return {
            "obstacles": len(self.static) + len(self.live),
            "static": len(self.static),
            "live": live,
            "overlapping": dict(overlapping),
            "revision": self.revision,
            "updates": self.updates,
            "rejected": self.rejected,
            "last_rejection": self.last_rejection,
            "last_change": self.last_change,
        }
