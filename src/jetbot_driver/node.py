"""The JetBot driver as an rclpy node (this module, :mod:`jetbot_driver.cli` and the motors node's
modules are the only ones of the package importing rclpy).

One driver per robot, in the robot's namespace (``-r __ns:=/jetbot1``); topics are relative:

=====================  ===============================  =============================================
topic                  type                             direction
=====================  ===============================  =============================================
``pose``               geometry_msgs/PoseStamped        subscribed (tracker or simulator), best effort
``plan``               nav_msgs/Path                    subscribed (planner), reliable
``cmd_vel``            geometry_msgs/Twist              published at ``control_rate_hz`` (TwistStamped
                                                        with ``cmd_vel_stamped:=true``), reliable
``driver_status``      std_msgs/String (JSON)           published on change and every
                                                        ``status_period_s``, transient local
``/formation/estop``   std_msgs/Bool                    subscribed, reliable + transient local
``/diagnostics``       diagnostic_msgs/DiagnosticArray  published every ``diagnostics_period_s``
=====================  ===============================  =============================================

Every control tick: :meth:`jetbot_driver.core.DriverCore.step` (safety gate, tracking, then the
control-barrier safety filter against the world's obstacles and walls and the other robots' newest
poses), publish the command. The driver does not write to the motors: ``jetbot-motors`` turns
``cmd_vel`` into throttles (and zeroes them when the commands stop). An e-stop ``true`` makes the
driver publish zero at once (from the e-stop callback, not at the next tick) and at every tick until a
``false`` arrives; it then follows its plan again. On shutdown (SIGINT, SIGTERM, or the executor
stopping) the node publishes zero velocity before it is destroyed (:meth:`DriverNode.on_shutdown`).
"""

from __future__ import annotations

import functools
import json
import threading
import time
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter

from formation_msgs_py import names
from formation_msgs_py.convert import (
    ConversionError,
    diagnostics_to_msg,
    path_to_arrays,
    pose_from_msg,
    stamp_to_seconds,
    string_msg,
    twist_to_msg,
)
from formation_msgs_py.qos import profile
from formation_msgs_py.runtime import declare_settings
from formation_msgs_py.world import WorldError, world_from_json

from .backends import DriverError
from .core import DriverCommand, DriverCore
from .health import driver_report
from .motors import estop_hold
from .safety import StopReason
from .settings import DriverSettings

#: Parameters that may be set while the driver runs (``formation-param set``); every other one is
#: read-only (the control rate and the timers, the message types, the start-up hold, switching the safety
#: filter off). They take effect at the next control tick.
LIVE_PARAMETERS = (
    "timeouts",
    "limits",
    "gains",
    "latency_compensation",
    "status_period_s",
    "barrier.obstacle_rate",
    "barrier.pair_rate",
    "barrier.obstacle_margin",
    "barrier.pair_margin",
    "barrier.own_share",
    "neighbour_window_s",
)

#: Zero commands published on shutdown (reliable QoS; a few, in case one is lost on a busy link).
_SHUTDOWN_ZEROS = 3


class DriverNode(Node):
    """JetBot driver node.

    Parameters
    ----------
    namespace : str
        Node namespace = robot id ('' to take it from ``-r __ns:=/<id>``).
    parameter_overrides : list of rclpy Parameter, optional
        Parameter values (tests); otherwise ``--ros-args -p`` / ``--params-file``.

    Raises
    ------
    DriverError
        For ``motors.*`` parameters (the motors moved to ``jetbot-motors``: a driver given them would
        silently drive nothing).
    """

    def __init__(
        self, namespace: str = "", parameter_overrides: list[Parameter] | None = None, **kwargs: Any
    ) -> None:
        super().__init__(
            names.DRIVER_NODE, namespace=namespace, parameter_overrides=parameter_overrides, **kwargs
        )
        moved = sorted(k for k in getattr(self, "_parameter_overrides", {}) if k.startswith("motors."))
        if moved:
            raise DriverError(
                f"parameters {moved} belong to jetbot-motors now (the driver only publishes cmd_vel): "
                "start `jetbot-motors --ros-args -r __ns:=/<robot id> -p motors.backend:=motorkit` "
                "beside the driver and move them there (config/ros/motors.yaml)"
            )
        self._lock = threading.Lock()
        self.settings: DriverSettings = declare_settings(
            self, DriverSettings, "jetbot_driver", live=LIVE_PARAMETERS, apply=self._apply_settings
        )
        s = self.settings
        self.core = DriverCore(s)
        self._closed = False
        import geometry_msgs.msg as gm

        cmd_type = gm.TwistStamped if s.cmd_vel_stamped else gm.Twist
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path
        from std_msgs.msg import Bool, String

        self._cmd_pub = self.create_publisher(cmd_type, names.CMD_VEL, profile(names.CMD_QOS))
        self._status_pub = self.create_publisher(
            String, names.DRIVER_STATUS, profile(names.DRIVER_STATUS_QOS)
        )
        self.create_subscription(
            PoseStamped, names.POSE, self._on_pose, profile(names.subscription_qos(names.POSE_QOS))
        )
        self.create_subscription(
            Path, names.PLAN, self._on_plan, profile(names.subscription_qos(names.PLAN_QOS))
        )
        self.create_subscription(
            Bool, names.ESTOP_TOPIC, self._on_estop, profile(names.subscription_qos(names.ESTOP_QOS))
        )
        self.create_subscription(
            String, names.WORLD_TOPIC, self._on_world, profile(names.subscription_qos(names.WORLD_QOS))
        )
        self._neighbour_subs: dict[str, Any] = {}
        self._diag_pub = self.create_publisher(
            DiagnosticArray, names.DIAGNOSTICS_TOPIC, profile(names.DIAGNOSTICS_QOS)
        )
        self._robot = self.get_namespace().strip("/") or "unnamed"
        self._timer = self.create_timer(1.0 / s.control_rate_hz, self._on_timer)
        self.create_timer(s.diagnostics_period_s, self._publish_diagnostics)
        self._t_start = time.monotonic()
        self._estop_seen = False
        self.core.starting = True
        self._last_reason: StopReason | str | None = "init"
        self._last_status = -1e18
        ns = self.get_namespace()
        if ns in ("", "/"):
            self.get_logger().warning(
                "no namespace: topics are /pose, /plan, /cmd_vel; use -r __ns:=/<robot id>"
            )
        self.get_logger().info(
            f"driver {ns}: control {s.control_rate_hz:g} Hz, pose timeout {s.timeouts.pose_timeout_s:g} s, "
            f"plan timeout {s.timeouts.plan_timeout_s:g} s, "
            f"limits v [{s.limits.v_min:g}, {s.limits.v_max:g}] m/s |omega| <= {s.limits.omega_max:g} rad/s, "
            f"cmd_vel {'TwistStamped' if s.cmd_vel_stamped else 'Twist'} (the wheels: jetbot-motors), "
            f"e-stop on {names.ESTOP_TOPIC}"
        )

    def now_s(self) -> float:
        return float(self.get_clock().now().nanoseconds) * 1e-9

    def _apply_settings(self, settings: DriverSettings, changed: Any) -> None:
        """A live parameter change (validated): the next control tick uses it."""
        with self._lock:
            self.settings = settings
            self.core.settings = settings

    # -- callbacks ------------------------------------------------------------------------------------

    def _on_pose(self, msg: Any) -> None:
        try:
            x, y, th, stamp = pose_from_msg(msg)
        except ConversionError as ex:
            self.get_logger().warning(f"ignoring pose: {ex}", throttle_duration_sec=5.0)
            return
        now = self.now_s()
        with self._lock:
            self.core.on_pose(x, y, th, stamp if stamp > 0 else now, now)

    def _on_plan(self, msg: Any) -> None:
        try:
            times, states, inputs = path_to_arrays(msg)
        except ConversionError as ex:
            self.get_logger().warning(f"ignoring plan: {ex}", throttle_duration_sec=5.0)
            return
        now = self.now_s()
        stamp = stamp_to_seconds(msg.header.stamp)
        with self._lock:
            self.core.on_plan(times, states, inputs, stamp if stamp > 0 else now, now)

    def _on_world(self, msg: Any) -> None:
        from geometry_msgs.msg import PoseStamped

        try:
            info = world_from_json(str(msg.data))
        except WorldError as ex:
            self.get_logger().warning(f"ignoring {names.WORLD_TOPIC}: {ex}", throttle_duration_sec=5.0)
            return
        with self._lock:
            self.core.on_world(info, self._robot)
        qos = profile(names.subscription_qos(names.POSE_QOS))
        for rid in info.robots:
            if rid != self._robot and rid not in self._neighbour_subs:
                self._neighbour_subs[rid] = self.create_subscription(
                    PoseStamped, names.pose_topic(rid), functools.partial(self._on_neighbour, rid), qos
                )

    def _on_neighbour(self, robot_id: str, msg: Any) -> None:
        try:
            x, y, _th, stamp = pose_from_msg(msg)
        except ConversionError:
            return
        with self._lock:
            self.core.on_neighbour_pose(robot_id, x, y, stamp if stamp > 0 else self.now_s())

    def _on_estop(self, msg: Any) -> None:
        engaged = bool(msg.data)
        with self._lock:
            self._estop_seen = True
            self.core.starting = False
            if self._closed or engaged == self.core.estop:
                return
            self.core.estop = engaged
            if engaged:  # zero now, not at the next tick
                self._tick(self.now_s())
        if engaged:
            self.get_logger().warning(f"e-stop engaged on {names.ESTOP_TOPIC}: zero until released")
        else:
            self.get_logger().info("e-stop released: following the plan again")

    def _on_timer(self) -> None:
        s = self.settings
        starting = False
        if self.core.starting:  # until the e-stop's state is known (graph query outside the lock)
            since = time.monotonic() - self._t_start
            n = self.count_publishers(names.ESTOP_TOPIC) if since >= s.startup_hold_s else 0
            starting = estop_hold(since, self._estop_seen, n, s.startup_hold_s, s.estop_wait_s)
        with self._lock:
            if self._closed:
                return
            if self.core.starting and not self._estop_seen:
                self.core.starting = starting
            self._tick(self.now_s())

    def _tick(self, now: float) -> None:
        """One control step at ``now``: command, publish, status on change (under the lock)."""
        cmd = self.core.step(now)
        self._send(cmd, now)
        if cmd.reason != self._last_reason or now - self._last_status >= self.settings.status_period_s:
            if cmd.reason != self._last_reason and cmd.reason is not None:
                self.get_logger().info(f"stopped: {cmd.reason.value}")
            elif cmd.reason != self._last_reason:
                self.get_logger().info("following the plan")
            self._last_reason = cmd.reason
            self._publish_status(now)

    def _send(self, cmd: DriverCommand, now: float) -> None:
        s = self.settings
        self._cmd_pub.publish(
            twist_to_msg(cmd.v, cmd.omega, s.cmd_vel_stamped, round(now * 1e9), s.base_frame)
        )

    def _publish_status(self, now: float) -> None:
        self._last_status = now
        self._status_pub.publish(string_msg(json.dumps(self.core.status(now))))

    def report(self) -> Any:
        """The driver's :class:`~formation_msgs_py.diagnostics.DiagnosticReport` now."""
        with self._lock:
            status = self.core.status(self.now_s())
        return driver_report(self.get_fully_qualified_name(), self._robot, status)

    def _publish_diagnostics(self) -> None:
        self._diag_pub.publish(diagnostics_to_msg([self.report()], int(self.get_clock().now().nanoseconds)))

    # -- shutdown -------------------------------------------------------------------------------------

    def on_shutdown(self) -> None:
        """Command zero (called before the node is destroyed, context still valid)."""
        with self._lock:
            if self._closed:
                return
            self.core.shutting_down = True
            now = self.now_s()
            cmd = self.core.step(now)
            for _ in range(_SHUTDOWN_ZEROS):
                self._send(cmd, now)
            self._publish_status(now)
            self._closed = True
        self.get_logger().info("shutdown: zero velocity commanded")
