"""``formation-sim-node``: simulated JetBots for running the whole stack without hardware.

Usage::

    formation-sim-node
    formation-sim-node --ros-args --params-file config/ros/sim.yaml
    formation-sim-node --ros-args -p scenario_file:=config/scenarios/seed_4.yaml -p pose_noise_m:=0.003

Every robot of the scenario starts at its start pose and integrates the ``/<id>/cmd_vel`` it receives
(:class:`formation_planner.ros.simlab.SimLab`: exact unicycle arcs, optional slip, command latency and
process noise). Each simulated robot behaves like a JetBot running ``jetbot-motors``: it stops when its
last command is ``cmd_timeout_s`` old (0.25 s, the motors node's parameter and default) and while
``/formation/estop`` is true (commands are ignored until a false). Every ``1 / rate_hz`` s the node
publishes, per robot:

* ``/<id>/ground_truth`` (``PoseStamped``, best effort): the true pose, stamped now;
* ``/<id>/pose`` (``PoseStamped``, best effort), exactly as the tracker would: stamped at capture time,
  optional measurement noise, published ``pose_latency_s`` after capture. ``publish_pose:=false`` turns
  it off, so that poses only come from a tracker rendering the ground truth (``overhead-tracker -p
  source:=synthetic``).

It also plays the camera for the scenario's moving and appearing obstacles: every
``1 / obstacle_rate_hz`` s it publishes each of them that exists then on ``/formation/obstacles``
(``visualization_msgs/MarkerArray``, ns ``sim``, id = the obstacle's index in the file, stamped now,
with its velocity and a lifetime of a few periods, so they vanish when the node stops) and deletes
those that disappeared. The scenario's clock starts at the first non-zero command (``obstacle_clock``
``first_motion``, as ``formation-sim``'s t = 0 is its first replan) or at the node's start; before,
they stand where they are at t = 0. The static obstacles are not published: the planner has them from
the same file.

Entry point: :func:`main`.
"""

from __future__ import annotations

import functools
import sys
from collections import deque
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter

from formation_msgs_py import names
from formation_msgs_py.convert import ConversionError, obstacles_to_msg, pose_to_msg, twist_from_msg
from formation_msgs_py.obstacles import ObstacleAction, ObstacleUpdate
from formation_msgs_py.qos import profile
from formation_msgs_py.runtime import declare_settings

from ..exceptions import ScenarioError
from ..scenario import Scenario, load_scenario
from .settings import SimNodeSettings, resolve_config_path
from .simlab import SimLab

PROG = "formation-sim-node"


#: Parameters that may be set while the simulator runs (the imperfections of the simulated robots and
#: camera); every other one is read-only (the scenario, the robots, the rate, the seed, what is
#: published).
LIVE_PARAMETERS = (
    "pose_noise_m",
    "heading_noise_rad",
    "process_noise",
    "slip",
    "cmd_latency_s",
    "cmd_timeout_s",
    "pose_latency_s",
)


class SimNode(Node):
    """Simulated lab node (see the module docstring)."""

    def __init__(
        self, namespace: str = "", parameter_overrides: list[Parameter] | None = None, **kwargs: Any
    ) -> None:
        super().__init__(
            names.SIM_NODE, namespace=namespace, parameter_overrides=parameter_overrides, **kwargs
        )
        from geometry_msgs.msg import PoseStamped

        self.settings: SimNodeSettings = declare_settings(
            self, SimNodeSettings, "formation_sim", live=LIVE_PARAMETERS, apply=self._apply_settings
        )
        s = self.settings
        import geometry_msgs.msg as gm

        cmd_type = gm.TwistStamped if s.cmd_vel_stamped else gm.Twist
        scen = load_scenario(resolve_config_path(s.scenario_file, "scenario_file"))
        ids = list(s.robots) if s.robots else list(scen.ids)
        unknown = [i for i in ids if i not in scen.ids]
        if unknown:
            raise ScenarioError(f"robots: unknown robot(s) {unknown}; the scenario has {list(scen.ids)}")
        starts = scen.starts[[scen.ids.index(i) for i in ids]]
        self.lab = SimLab(ids, starts, s, self.now_s())
        self._pose_pubs = {
            rid: self.create_publisher(
                PoseStamped, names.relative(names.pose_topic(rid)), profile(names.POSE_QOS)
            )
            for rid in ids
        }
        self._truth_pubs = {
            rid: self.create_publisher(
                PoseStamped, names.relative(names.ground_truth_topic(rid)), profile(names.GROUND_TRUTH_QOS)
            )
            for rid in ids
        }
        cmd_qos = profile(names.subscription_qos(names.CMD_QOS))
        for rid in ids:
            self.create_subscription(
                cmd_type,
                names.relative(names.cmd_vel_topic(rid)),
                functools.partial(self._on_cmd, rid),
                cmd_qos,
            )
        from std_msgs.msg import Bool

        self.create_subscription(
            Bool, names.ESTOP_TOPIC, self._on_estop, profile(names.subscription_qos(names.ESTOP_QOS))
        )
        self._pending: deque[tuple[float, int, Any]] = deque()  # (publish at, stamp ns, poses)
        self._timeouts_seen = [0] * len(ids)
        self._timer = self.create_timer(1.0 / s.rate_hz, self._on_timer)
        self.scenario = scen
        self._dynamic = dynamic_obstacles(scen)
        self.obstacle_t0: float | None = self.now_s() if s.obstacle_clock == "start" else None
        if self._dynamic and s.obstacle_rate_hz > 0:
            from visualization_msgs.msg import MarkerArray

            self._obstacle_pub = self.create_publisher(
                MarkerArray, names.relative(names.OBSTACLES_TOPIC), profile(names.OBSTACLES_QOS)
            )
            self.create_timer(1.0 / s.obstacle_rate_hz, self._publish_obstacles)
            self.get_logger().info(
                f"publishing {len(self._dynamic)} moving or appearing obstacle(s) of {scen.name} on "
                f"{names.OBSTACLES_TOPIC} at {s.obstacle_rate_hz:g} Hz (clock from "
                f"{'the node start' if s.obstacle_clock == 'start' else 'the first non-zero command'})"
            )
        self.get_logger().info(
            f"simulating {ids} of {scen.name} at {s.rate_hz:g} Hz (pose noise {s.pose_noise_m:g} m, "
            f"slip {s.slip:g}, cmd latency {s.cmd_latency_s:g} s, cmd timeout {s.cmd_timeout_s:g} s, "
            f"pose latency {s.pose_latency_s:g} s, "
            f"poses {'published' if s.publish_pose else 'off (from a tracker)'})"
        )

    def now_s(self) -> float:
        return float(self.get_clock().now().nanoseconds) * 1e-9

    def _apply_settings(self, settings: SimNodeSettings, changed: Any) -> None:
        """A live parameter change (validated; on the executor thread, like every callback of this
        single-threaded node): the simulated robots use it from the next step on."""
        self.settings = settings
        self.lab.advance(self.now_s())  # what happened so far, with the old settings
        self.lab.settings = settings

    def _on_cmd(self, robot_id: str, msg: Any) -> None:
        try:
            v, w = twist_from_msg(msg)
        except ConversionError as ex:
            self.get_logger().warning(f"ignoring cmd_vel of {robot_id}: {ex}", throttle_duration_sec=5.0)
            return
        now = self.now_s()
        self.lab.advance(now)
        self.lab.command(robot_id, v, w, now)
        if self.obstacle_t0 is None and (v != 0.0 or w != 0.0) and not self.lab.estopped:
            self.obstacle_t0 = now
            if self._dynamic:
                self.get_logger().info("first motion: the scenario's obstacles start moving")

    def _publish_obstacles(self) -> None:
        now_ns = int(self.get_clock().now().nanoseconds)
        t = 0.0 if self.obstacle_t0 is None else now_ns * 1e-9 - self.obstacle_t0
        life = 3.0 / self.settings.obstacle_rate_hz + 0.5
        ups = obstacle_updates(self.scenario, self._dynamic, t, self.obstacle_t0 is not None, now_ns, life)
        self._obstacle_pub.publish(obstacles_to_msg(ups))

    def _on_estop(self, msg: Any) -> None:
        engaged = bool(msg.data)
        if engaged == self.lab.estopped:
            return
        now = self.now_s()
        self.lab.advance(now)
        self.lab.estop(engaged, now)
        if engaged:
            self.get_logger().warning("e-stop engaged: every robot stopped until a release")
        else:
            self.get_logger().info("e-stop released: the robots follow their next commands")

    def _on_timer(self) -> None:
        now_ns = int(self.get_clock().now().nanoseconds)
        now = now_ns * 1e-9
        self.lab.advance(now)
        s = self.settings
        for r, n in enumerate(self.lab.timeouts_of):
            if n != self._timeouts_seen[r]:
                self._timeouts_seen[r] = n
                self.get_logger().warning(
                    f"{self.lab.ids[r]}: no cmd_vel for {s.cmd_timeout_s:g} s: stopped "
                    "(as jetbot-motors does)"
                )
        if s.publish_ground_truth:
            truth = self.lab.truth()
            for r, rid in enumerate(self.lab.ids):
                x, y, th = truth[r]
                self._truth_pubs[rid].publish(pose_to_msg(x, y, th, stamp_ns=now_ns))
        if s.publish_pose:
            self._pending.append((now + s.pose_latency_s, now_ns, self.lab.measure()))
            while self._pending and self._pending[0][0] <= now + 1e-6:
                _, stamp_ns, poses = self._pending.popleft()
                for r, rid in enumerate(self.lab.ids):
                    x, y, th = poses[r]
                    self._pose_pubs[rid].publish(pose_to_msg(x, y, th, stamp_ns=stamp_ns))


#: Namespace of the simulator's obstacles on ``/formation/obstacles``.
SIM_OBSTACLE_NS = "sim"


def dynamic_obstacles(scen: Scenario) -> tuple[int, ...]:
    """Indices of the scenario's obstacles that move, appear or disappear."""
    out = []
    for k in range(len(scen.obstacles)):
        m = scen.motion(k)
        if m.moving or m.appears > 0.0 or m.disappears != float("inf"):
            out.append(k)
    return tuple(out)


def obstacle_updates(
    scen: Scenario, which: tuple[int, ...], t: float, running: bool, stamp_ns: int, lifetime_s: float
) -> list[ObstacleUpdate]:
    """The ``/formation/obstacles`` markers for obstacles ``which`` at scenario time ``t`` (s): an ADD
    where each is then (moving at its velocity once the clock is ``running``), a DELETE for those that
    do not exist then (pure)."""
    out = []
    for k in which:
        m = scen.motion(k)
        label = scen.obstacle_names[k] if scen.obstacle_names else ""
        if not m.exists(t):
            out.append(ObstacleUpdate(ObstacleAction.DELETE, SIM_OBSTACLE_NS, k))
            continue
        poly = scen.obstacles[k].translated((t * m.velocity[0], t * m.velocity[1]))
        vel = m.velocity if running else (0.0, 0.0)
        verts = tuple((float(x), float(y)) for x, y in poly.vertices)
        out.append(
            ObstacleUpdate(ObstacleAction.ADD, SIM_OBSTACLE_NS, k, verts, vel, stamp_ns, lifetime_s, label)
        )
    return out


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``formation-sim-node``; returns the exit status (2 for bad parameters)."""
    from formation_msgs_py.runtime import node_main

    return node_main(PROG, __doc__, lambda: [SimNode()], argv)


if __name__ == "__main__":
    sys.exit(main())
