"""The driver's decision loop without ROS: newest pose and plan in, velocity command out (pure).

:class:`DriverCore` keeps the newest pose and plan; :meth:`DriverCore.step` is called at the control rate
with the node's clock and returns a :class:`DriverCommand`: zero with a :class:`StopReason` when the
safety gate says so, else the tracking controller's command towards the plan's reference at ``now``.

Latency compensation: a pose is stamped when it was captured; with ``latency_compensation`` the pose is
predicted forward to ``now`` by integrating the commands this driver sent since the capture (exact arcs
of the unicycle), so the controller compares the reference at ``now`` with where the robot is now.

Safety filter: once the world is known (:meth:`DriverCore.on_world`, from ``/formation/world``), every
tracking command passes :func:`jetbot_driver.barrier.filter_commands` against the obstacles (where they
are now), the walls and the other robots (:meth:`DriverCore.on_neighbour_pose`: their newest poses
predicted to now at their measured velocities), whatever the plan says.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .barrier import BarrierWorld, Bound, Discs, ccw, estimate_velocity, filter_commands
from .controller import reference_at, tracking_command
from .safety import StopReason, safety_gate
from .settings import DriverSettings

if TYPE_CHECKING:
    from formation_msgs_py.world import WorldInfo

FloatArray = NDArray[np.float64]

#: Commands kept for latency compensation (a few seconds at any sensible control rate).
_HISTORY = 256


@dataclass(frozen=True)
class DriverCommand:
    """One control step's output: ``v`` (m/s), ``omega`` (rad/s), and why it is zero (None: tracking)."""

    v: float
    omega: float
    reason: StopReason | None

    @property
    def stopped(self) -> bool:
        return self.reason is not None


def predict_pose(
    pose: FloatArray, commands: list[tuple[float, float, float]], t_from: float, t_to: float
) -> FloatArray:
    """``pose`` at ``t_from`` moved to ``t_to`` under the piecewise-constant commands ``(t, v, omega)``
    (each in force from its time until the next)."""
    x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
    if t_to <= t_from or not commands:
        return np.array([x, y, th])
    for i, (tc, v, w) in enumerate(commands):
        t_next = commands[i + 1][0] if i + 1 < len(commands) else t_to
        a, b = max(tc, t_from), min(t_next, t_to)
        if b <= a:
            continue
        h = b - a
        if abs(w) < 1e-9:
            x += v * h * math.cos(th)
            y += v * h * math.sin(th)
        else:
            x += v / w * (math.sin(th + w * h) - math.sin(th))
            y -= v / w * (math.cos(th + w * h) - math.cos(th))
            th += w * h
    return np.array([x, y, th])


class DriverCore:
    """Safety gate + tracking controller for one robot (no ROS; the node feeds it messages)."""

    def __init__(self, settings: DriverSettings) -> None:
        self.settings = settings
        self.pose: FloatArray | None = None
        self.pose_stamp: float | None = None
        self.pose_received: float | None = None
        self.plan_times: FloatArray | None = None
        self.plan_states: FloatArray | None = None
        self.plan_inputs: FloatArray | None = None
        self.plan_stamp: float | None = None
        self.plan_received: float | None = None
        self.shutting_down = False
        self.estop = False  # /formation/estop engaged: zero until released
        self.starting = False  # not known yet whether an e-stop stands
        self.last: DriverCommand = DriverCommand(0.0, 0.0, StopReason.NO_POSE)
        self._sent: deque[tuple[float, float, float]] = deque(maxlen=_HISTORY)
        # the safety filter's world: (radius, d_min, arena, obstacles (vertices, velocity), t_ref)
        self.robot_id = ""
        self.world: WorldInfo | None = None
        self.neighbours: dict[str, deque[tuple[float, float, float]]] = {}
        self.filter_bound: str | None = None  # what limited the last command (None: nothing)

    def on_pose(self, x: float, y: float, theta: float, stamp: float, received: float) -> None:
        """A measured pose captured at ``stamp`` that arrived at ``received`` (s). Older poses than the
        newest one are ignored (a best-effort stream may reorder)."""
        if self.pose_stamp is not None and stamp < self.pose_stamp:
            return
        self.pose = np.array([x, y, theta], dtype=float)
        self.pose_stamp = stamp
        self.pose_received = received

    def on_plan(
        self, times: FloatArray, states: FloatArray, inputs: FloatArray, stamp: float, received: float
    ) -> None:
        """A plan: sample times (s), states (N+1, 3), feedforward inputs (N, 2); ``stamp`` is the plan's
        header stamp (when it was made, s)."""
        self.plan_times = np.asarray(times, dtype=float)
        self.plan_states = np.asarray(states, dtype=float)
        self.plan_inputs = np.asarray(inputs, dtype=float)
        self.plan_stamp = stamp
        self.plan_received = received

    def on_world(self, info: WorldInfo, robot_id: str) -> None:
        """The world of the safety filter (``/formation/world``) for this robot."""
        self.world = info
        self.robot_id = robot_id
        for rid in list(self.neighbours):
            if rid not in info.robots:
                del self.neighbours[rid]

    def on_neighbour_pose(self, robot_id: str, x: float, y: float, stamp: float) -> None:
        """Another robot's measured position at ``stamp`` (s)."""
        if robot_id == self.robot_id:
            return
        q = self.neighbours.setdefault(robot_id, deque(maxlen=64))
        if q and stamp <= q[-1][0]:
            return
        q.append((stamp, x, y))

    def _filter(self, pose: FloatArray, v: float, w: float, now: float) -> tuple[float, float]:
        """The safety filter on the command ``(v, w)`` at ``pose`` (``now``, s)."""
        info = self.world
        if info is None or not self.settings.barrier.enabled or self.robot_id not in info.robots:
            self.filter_bound = None
            return v, w
        win = self.settings.neighbour_window_s
        pos, vel = [], []
        for q in self.neighbours.values():
            if not q:
                continue
            t_last, x, y = q[-1]
            recent = [r for r in q if r[0] >= t_last - win]
            ve = estimate_velocity([r[0] for r in recent], [(r[1], r[2]) for r in recent])
            age = now - t_last
            if age > self.settings.timeouts.pose_timeout_s:
                ve = np.zeros(2)  # a silent neighbour: where it was last seen
                age = 0.0
            pos.append((x + ve[0] * max(age, 0.0), y + ve[1] * max(age, 0.0)))
            vel.append(ve)
        tau = now - info.t_ref
        polys = tuple(ccw(np.asarray(vs, dtype=float) + tau * np.asarray(vl)) for _, vs, vl in info.obstacles)
        vels = np.array([vl for _, _, vl in info.obstacles], dtype=float).reshape(-1, 2)
        world = BarrierWorld(polys, info.arena, info.d_min, vels if np.any(vels != 0.0) else None)
        others = Discs.robots(np.array(pos).reshape(-1, 2), np.array(vel).reshape(-1, 2), info.d_min)
        lim = self.settings.limits
        res = filter_commands(
            pose[None, :],
            [v],
            [w],
            [info.robots[self.robot_id]],
            world,
            others,
            lim.v_min,
            lim.v_max,
            self.settings.barrier,
        )
        b = int(res.bound[0])
        self.filter_bound = None if b == int(Bound.NONE) else Bound(b).name.lower()
        return float(res.v[0]), float(res.omega[0])

    def gate(self, now: float) -> StopReason | None:
        if self.shutting_down:
            return StopReason.SHUTDOWN
        if self.estop:
            return StopReason.ESTOP
        end = float(self.plan_times[-1]) if self.plan_times is not None else None
        reason = safety_gate(
            now,
            self.settings.timeouts,
            self.pose_stamp,
            self.pose_received,
            self.plan_stamp,
            self.plan_received,
            end,
        )
        if reason is None and self.starting:
            return StopReason.STARTING
        return reason

    def estimated_pose(self, now: float) -> FloatArray | None:
        """The newest pose, predicted to ``now`` when latency compensation is on."""
        if self.pose is None or self.pose_stamp is None:
            return None
        if not self.settings.latency_compensation:
            return self.pose.copy()
        t_to = min(now, self.pose_stamp + self.settings.timeouts.pose_timeout_s)
        cmds = [c for c in self._sent if c[0] < t_to]
        # the command in force at the capture time is the last one sent before it
        before = [c for c in cmds if c[0] <= self.pose_stamp]
        used = ([before[-1]] if before else []) + [c for c in cmds if c[0] > self.pose_stamp]
        return predict_pose(self.pose, used, self.pose_stamp, t_to)

    def step(self, now: float) -> DriverCommand:
        """The command for ``now`` (s, the node's clock); remembers it for latency compensation."""
        reason = self.gate(now)
        if reason is not None:
            cmd = DriverCommand(0.0, 0.0, reason)
        else:
            assert (
                self.plan_times is not None and self.plan_states is not None and self.plan_inputs is not None
            )
            pose = self.estimated_pose(now)
            assert pose is not None
            ref, v_ref, w_ref = reference_at(self.plan_times, self.plan_states, self.plan_inputs, now)
            v, w = tracking_command(pose, ref, v_ref, w_ref, self.settings.gains, self.settings.limits)
            v, w = self._filter(pose, v, w, now)
            cmd = DriverCommand(v, w, None)
        self._sent.append((now, cmd.v, cmd.omega))
        self.last = cmd
        return cmd

    def status(self, now: float) -> dict[str, object]:
        """The ``driver_status`` mapping: state, reason, last command, pose and plan ages (s)."""
        c = self.last
        return {
            "state": "stopped" if c.stopped else "following",
            "reason": c.reason.value if c.reason is not None else None,
            "cmd": [round(c.v, 4), round(c.omega, 4)],
            "pose_age_s": None if self.pose_stamp is None else round(now - self.pose_stamp, 3),
            "plan_age_s": None if self.plan_stamp is None else round(now - self.plan_stamp, 3),
            "plan_remaining_s": None
            if self.plan_times is None
            else round(float(self.plan_times[-1]) - now, 3),
            "estop": self.estop,
            "filter": self.filter_bound,
            "world": self.world is not None,
            "stamp": round(now, 6),
        }
