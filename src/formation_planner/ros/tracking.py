"""Is each robot following its plan? The planner node's watch on measured motion (pure: no ROS).

A robot whose driver died with its motors running, whose wheel slips or stalls, or that someone picks
up, no longer moves as planned. :class:`TrackingMonitor` compares each robot's measured poses with the
plans sent to it and marks it *uncontrolled* when its motion has left them, by position or by velocity,
for ``persist_s``; it is controlled again once both errors have stayed within their thresholds for
``clear_s``. Every uncontrolled robot comes with its velocity estimated from its poses, so that the
planners can treat it as a moving obstacle.

Errors, for the newest pose of a robot (stamp ``t``):

position error
    Distance from where the plan that was in force at ``t - lookback_s`` puts the robot at ``t``
    (default ``lookback_s`` 0: the plan in force at ``t``). A plan is in force from when it was
    published. Every replan starts from the measured poses, so this error only grows over the time
    since the last replan; a larger ``lookback_s`` also counts the replans' own changes (on a
    healthy run of the simulated lab, seed 4 with 3 mm pose noise, the 99th percentile is 0.02 m
    with no lookback and 0.12 m with 0.5 s).
velocity error
    Norm of the difference between the measured velocity (least-squares slope of the positions over
    the last ``window_s``) and the planned velocity averaged over the same poses (each pose against the
    plan in force when it was taken). This is the error that sees a robot driving on when its plans
    say stop, or standing when they say go.

Thresholds: ``threshold_multiple`` (3) times the 99th percentile of each error in healthy runs
(``position_error_p99_m`` 0.06 m, ``velocity_error_p99_mps`` 0.08 m/s: 0.18 m and 0.24 m/s). The
defaults are the percentiles of five ``formation-demo`` runs that reached their goals without a
collision (seeds 1-4 with MILP, ``ccilq_square`` with CCILQ, three of them with 3 mm pose noise;
2748 evaluations: p99 0.058 m and 0.078 m/s), measured with ``scripts/tracking_stats.py``, which
measures them on any recorded run, a real lab's included.

Entry points: :class:`UncontrolledSettings`, :class:`TrackingMonitor`, :func:`lsq_velocity`.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Plans kept per robot (10 Hz replans: several seconds, more than any lookback).
_PLANS_KEPT = 64


@dataclass(frozen=True)
class UncontrolledSettings:
    """When a robot counts as not following its plan (``uncontrolled.*`` parameters of the planner).

    Attributes
    ----------
    enabled : bool
        Watch the robots at all.
    position_error_p99_m : float
        99th percentile of the position error of robots that follow their plans, m (measured).
    velocity_error_p99_mps : float
        99th percentile of the velocity error of robots that follow their plans, m/s (measured).
    threshold_multiple : float
        A robot beyond this multiple of either p99 is leaving its plan.
    lookback_s : float
        The position error is taken against the plan in force this long before the pose, s (0: the
        plan in force at the pose).
    window_s : float
        Poses of this window give the measured velocity (least squares), s.
    persist_s : float
        Beyond a threshold for this long (by pose stamps): uncontrolled, s.
    clear_s : float
        Within both thresholds for this long: controlled again, s.
    grace_s : float
        After a reset (a new goal, the e-stop released, planning restarted after a hold) nothing is
        judged for this long, s: robots starting from rest take about a second to settle on their
        plans (the first plans ask for full speed at once).
    """

    enabled: bool = True
    position_error_p99_m: float = field(default=0.06, metadata={"gt": 0.0})
    velocity_error_p99_mps: float = field(default=0.08, metadata={"gt": 0.0})
    threshold_multiple: float = field(default=3.0, metadata={"ge": 1.0})
    lookback_s: float = field(default=0.0, metadata={"ge": 0.0, "le": 5.0})
    window_s: float = field(default=0.4, metadata={"gt": 0.0, "le": 5.0})
    persist_s: float = field(default=0.2, metadata={"ge": 0.0, "le": 5.0})
    clear_s: float = field(default=1.0, metadata={"ge": 0.0, "le": 30.0})
    grace_s: float = field(default=1.0, metadata={"ge": 0.0, "le": 30.0})

    @property
    def position_threshold_m(self) -> float:
        return self.threshold_multiple * self.position_error_p99_m

    @property
    def velocity_threshold_mps(self) -> float:
        return self.threshold_multiple * self.velocity_error_p99_mps


@dataclass(frozen=True)
class RobotTracking:
    """One robot's errors at its newest pose (``stamp``), its estimated velocity and its verdict."""

    stamp: float
    position_error_m: float
    velocity_error_mps: float
    velocity: tuple[float, float]
    uncontrolled: bool
    since: float | None = None  # pose stamp from which it counts as uncontrolled

    def to_dict(self) -> dict[str, object]:
        return {
            "v": [round(self.velocity[0], 4), round(self.velocity[1], 4)],
            "position_error_m": round(self.position_error_m, 4),
            "velocity_error_mps": round(self.velocity_error_mps, 4),
            "since": self.since,
        }


def lsq_velocity(times: FloatArray, xy: FloatArray) -> tuple[float, float]:
    """Least-squares velocity ``(vx, vy)`` (m/s) of positions ``xy`` (K, 2) at ``times`` (K,), K >= 2."""
    t = np.asarray(times, dtype=float)
    p = np.asarray(xy, dtype=float)
    tc = t - t.mean()
    den = float(tc @ tc)
    if den <= 0.0:
        return 0.0, 0.0
    v = tc @ (p - p.mean(axis=0)) / den
    return float(v[0]), float(v[1])


class _PlanRecord:
    """One plan sent to a robot: when, its sample times and positions, its step velocities."""

    def __init__(self, published: float, times: FloatArray, xy: FloatArray) -> None:
        self.published = published
        self.times = times
        self.xy = xy
        self._t = [float(v) for v in times]
        if len(times) >= 2:
            steps = np.diff(xy, axis=0) / np.diff(times)[:, None]
            self._v = [(float(a), float(b)) for a, b in steps]
        else:
            self._v = []

    def position(self, t: float) -> FloatArray:
        x = np.interp(t, self.times, self.xy[:, 0])
        y = np.interp(t, self.times, self.xy[:, 1])
        return np.array([x, y])

    def velocity(self, t: float) -> tuple[float, float]:
        """Planned velocity at ``t``: the step's, zero outside the plan."""
        if not self._v or t < self._t[0] or t >= self._t[-1]:
            return 0.0, 0.0
        k = min(max(bisect.bisect_right(self._t, t) - 1, 0), len(self._v) - 1)
        return self._v[k]


@dataclass
class _Robot:
    poses: deque[tuple[float, float, float]] = field(default_factory=lambda: deque(maxlen=512))
    plans: deque[_PlanRecord] = field(default_factory=lambda: deque(maxlen=_PLANS_KEPT))
    exceed_since: float | None = None
    within_since: float | None = None
    uncontrolled_since: float | None = None
    last: RobotTracking | None = None


class TrackingMonitor:
    """Watches robots ``ids`` (see the module docstring)."""

    def __init__(self, ids: Iterable[str], settings: UncontrolledSettings | None = None) -> None:
        self.ids = tuple(ids)
        self.settings = settings or UncontrolledSettings()
        self._robots = {i: _Robot() for i in self.ids}
        self._judge_from = -math.inf

    def reset(self, now: float) -> None:
        """Forget every pose, plan and verdict; judge nothing before ``now + grace_s``."""
        self._robots = {i: _Robot() for i in self.ids}
        self._judge_from = now + self.settings.grace_s

    def on_pose(self, robot_id: str, stamp: float, x: float, y: float) -> None:
        r = self._robots.get(robot_id)
        if r is None or not all(math.isfinite(v) for v in (stamp, x, y)):
            return
        if r.poses and stamp <= r.poses[-1][0]:
            return
        r.poses.append((float(stamp), float(x), float(y)))
        horizon = stamp - 2.0 * max(self.settings.window_s, self.settings.lookback_s) - 1.0
        while r.poses and r.poses[0][0] < horizon:
            r.poses.popleft()

    def on_plan(self, robot_id: str, times: FloatArray, xy: FloatArray, published: float) -> None:
        """A plan sent to ``robot_id`` at ``published`` (s): sample times (N+1,) and positions (N+1, 2)."""
        r = self._robots.get(robot_id)
        if r is None or len(times) == 0:
            return
        r.plans.append(
            _PlanRecord(float(published), np.asarray(times, dtype=float), np.asarray(xy, dtype=float)[:, :2])
        )

    def _in_force(self, r: _Robot, t: float) -> _PlanRecord | None:
        for p in reversed(r.plans):
            if p.published <= t:
                return p
        return None

    def _judge(self, rid: str, r: _Robot) -> RobotTracking | None:
        s = self.settings
        if len(r.poses) < 4:
            return None
        ts = r.poses[-1][0]
        window = [p for p in r.poses if p[0] >= ts - s.window_s]
        if len(window) < 4 or window[-1][0] - window[0][0] < 0.5 * s.window_s:
            return None
        ref = self._in_force(r, ts - s.lookback_s)
        first = self._in_force(r, window[0][0])
        if ref is None or first is None:  # no plan in force that long ago (since the last reset)
            return None
        arr = np.asarray(window)
        v_meas = lsq_velocity(arr[:, 0], arr[:, 1:3])
        # each pose against the plan in force when it was taken (plans are kept in publishing order)
        published = [p.published for p in r.plans]
        sx = sy = 0.0
        for t in arr[:, 0]:
            i = bisect.bisect_right(published, float(t)) - 1
            if i >= 0:
                vx, vy = r.plans[i].velocity(float(t))
                sx += vx
                sy += vy
        v_plan = (sx / len(arr), sy / len(arr))
        pos_err = float(np.hypot(*(arr[-1, 1:3] - ref.position(ts))))
        vel_err = float(np.hypot(v_meas[0] - v_plan[0], v_meas[1] - v_plan[1]))
        beyond = pos_err > s.position_threshold_m or vel_err > s.velocity_threshold_mps
        if beyond:
            r.within_since = None
            if r.exceed_since is None:
                r.exceed_since = ts
            if r.uncontrolled_since is None and ts - r.exceed_since >= s.persist_s:
                r.uncontrolled_since = r.exceed_since
        else:
            r.exceed_since = None
            if r.within_since is None:
                r.within_since = ts
            if r.uncontrolled_since is not None and ts - r.within_since >= s.clear_s:
                r.uncontrolled_since = None
        return RobotTracking(
            ts, pos_err, vel_err, v_meas, r.uncontrolled_since is not None, r.uncontrolled_since
        )

    def evaluate(self, now: float, skip: Iterable[str] = ()) -> dict[str, RobotTracking]:
        """Judge every robot not in ``skip`` (e.g. stale ones) at its newest pose; ``now`` is the tick's
        time, s. Returns the robots that could be judged (enough poses, a plan in force)."""
        if not self.settings.enabled or now < self._judge_from:
            return {}
        out: dict[str, RobotTracking] = {}
        skipped = set(skip)
        for rid, r in self._robots.items():
            if rid in skipped:
                r.last = None
                continue
            t = self._judge(rid, r)
            r.last = t
            if t is not None:
                out[rid] = t
        return out

    def uncontrolled(self) -> dict[str, RobotTracking]:
        """The robots marked uncontrolled at the last :meth:`evaluate`."""
        return {rid: r.last for rid, r in self._robots.items() if r.last is not None and r.last.uncontrolled}

    def velocities(self) -> Mapping[str, tuple[float, float]]:
        """Estimated velocity ``(vx, vy)`` (m/s) of every uncontrolled robot."""
        return {rid: t.velocity for rid, t in self.uncontrolled().items()}
