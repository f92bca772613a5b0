"""The JetBot's motors node: the only process that writes to the motor HAT (imports rclpy).

One per robot, in the robot's namespace (``-r __ns:=/jetbot1``):

=====================  ==============================  ==============================================
topic                  type                            direction
=====================  ==============================  ==============================================
``cmd_vel``            geometry_msgs/Twist             subscribed (the driver), reliable; TwistStamped
                                                       with ``cmd_vel_stamped:=true``
``/formation/estop``   std_msgs/Bool                   subscribed, reliable + transient local
``/diagnostics``       diagnostic_msgs/DiagnosticArray published every ``diagnostics_period_s``
=====================  ==============================  ==============================================

Every command goes through :class:`jetbot_driver.motors.MotorGate` and, unless ignored, to the motor
backend (differential-drive kinematics and the wheel calibration of ``motors.*``). The wheels are
zeroed when no command has arrived for ``cmd_timeout_s``, on the e-stop, on SIGINT/SIGTERM
(:meth:`MotorsNode.on_shutdown`) and at interpreter exit (``atexit``).

The timeout runs on the node's own watchdog thread (``watchdog_rate_hz``, monotonic clock), not on an
executor timer: a stuck executor (a callback that never returns, a starved thread) cannot hold it
back; commands stop arriving and the watchdog zeroes the wheels. The watchdog shares one lock with the
command callback, held only for the gate's arithmetic and the two throttle writes. Nothing inside the
process helps when the whole process is frozen (SIGSTOP) or killed (SIGKILL): for the latter the
systemd unit runs ``jetbot-motors-off`` (``config/systemd/``).
"""

from __future__ import annotations

import atexit
import contextlib
import threading
import time
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter

from formation_msgs_py import names
from formation_msgs_py.convert import ConversionError, diagnostics_to_msg, stamp_to_seconds, twist_from_msg
from formation_msgs_py.qos import profile
from formation_msgs_py.runtime import declare_settings

from .backends import MotorBackend, make_backend
from .health import motors_report
from .motor_settings import MotorsNodeSettings
from .motors import MotorDecision, MotorGate, estop_hold

#: Parameters that may be set while the motors node runs; every other one is read-only (the backend,
#: its I2C address and channels, the message type, the start-up hold, the watchdog and diagnostics rates).
#: The command timeout applies from the watchdog's next check, the wheel calibration from the next command.
LIVE_PARAMETERS = (
    "cmd_timeout_s",
    "motors.wheel_separation_m",
    "motors.wheel_diameter_m",
    "motors.max_wheel_speed_radps",
    "motors.left_scale",
    "motors.right_scale",
    "motors.min_throttle",
)


class MotorsNode(Node):
    """JetBot motors node.

    Parameters
    ----------
    namespace : str
        Node namespace = robot id ('' to take it from ``-r __ns:=/<id>``).
    parameter_overrides : list of rclpy Parameter, optional
        Parameter values (tests); otherwise ``--ros-args -p`` / ``--params-file``.
    backend : MotorBackend, optional
        Motor backend (default: the one ``motors.backend`` names).
    """

    def __init__(
        self,
        namespace: str = "",
        parameter_overrides: list[Parameter] | None = None,
        backend: MotorBackend | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(
            names.MOTORS_NODE, namespace=namespace, parameter_overrides=parameter_overrides, **kwargs
        )
        self._lock = threading.Lock()
        self.settings: MotorsNodeSettings = declare_settings(
            self, MotorsNodeSettings, "jetbot_motors", live=LIVE_PARAMETERS, apply=self._apply_settings
        )
        s = self.settings
        self.backend: MotorBackend = backend if backend is not None else make_backend(s.motors)
        self.gate = MotorGate(s.cmd_timeout_s)
        self._t_start = time.monotonic()
        self._estop_seen = False
        self._error: str | None = None
        self._closed = False
        atexit.register(self._zero_at_exit)
        import geometry_msgs.msg as gm
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Bool

        self._robot = self.get_namespace().strip("/") or "unnamed"
        self.create_subscription(
            gm.TwistStamped if s.cmd_vel_stamped else gm.Twist,
            names.CMD_VEL,
            self._on_cmd,
            profile(names.subscription_qos(names.CMD_QOS)),
        )
        self.create_subscription(
            Bool, names.ESTOP_TOPIC, self._on_estop, profile(names.subscription_qos(names.ESTOP_QOS))
        )
        self._diag_pub = self.create_publisher(
            DiagnosticArray, names.DIAGNOSTICS_TOPIC, profile(names.DIAGNOSTICS_QOS)
        )
        self.create_timer(s.diagnostics_period_s, self._publish_diagnostics)
        self._halt = threading.Event()
        self._watchdog = threading.Thread(target=self._watch, name="jetbot_motors_watchdog", daemon=True)
        self._watchdog.start()
        ns = self.get_namespace()
        if ns in ("", "/"):
            self.get_logger().warning("no namespace: subscribing to /cmd_vel; use -r __ns:=/<robot id>")
        self.get_logger().info(
            f"motors {ns}: backend {self.backend.name}, cmd timeout {s.cmd_timeout_s:g} s "
            f"(watchdog {s.watchdog_rate_hz:g} Hz), "
            f"cmd_vel {'TwistStamped' if s.cmd_vel_stamped else 'Twist'}, "
            f"e-stop on {names.ESTOP_TOPIC}"
        )

    def _apply_settings(self, settings: MotorsNodeSettings, changed: Any) -> None:
        """A live parameter change (validated): the watchdog and the next command use it."""
        with self._lock:
            self.settings = settings
            self.gate.cmd_timeout_s = settings.cmd_timeout_s
            if hasattr(self.backend, "settings"):
                self.backend.settings = settings.motors  # the calibration of the next throttles

    # -- writing the motors (always under self._lock) ---------------------------------------------------

    def _apply(self, d: MotorDecision) -> None:
        try:
            if d.zero:
                self.backend.stop()
            else:
                self.backend.drive(d.v, d.omega)
            self._error = None
        except Exception as ex:  # an I2C error: report it, and try to leave the wheels at zero
            self._error = f"{type(ex).__name__}: {ex}"
            self.get_logger().error(f"motor write failed: {self._error}", throttle_duration_sec=2.0)
            with contextlib.suppress(Exception):
                self.backend.stop()

    # -- callbacks --------------------------------------------------------------------------------------

    def _on_cmd(self, msg: Any) -> None:
        received = time.monotonic()
        try:
            v, w = twist_from_msg(msg)
        except ConversionError as ex:
            self.get_logger().warning(f"zeroing on a bad command: {ex}", throttle_duration_sec=5.0)
            v, w = float("nan"), float("nan")  # the gate zeroes non-finite commands
        age = None
        if hasattr(msg, "header"):
            stamp = stamp_to_seconds(msg.header.stamp)
            if stamp > 0:
                age = float(self.get_clock().now().nanoseconds) * 1e-9 - stamp
        s = self.settings
        hold = not self._estop_seen and estop_hold(
            received - self._t_start,
            self._estop_seen,
            self.count_publishers(names.ESTOP_TOPIC),
            s.startup_hold_s,
            s.estop_wait_s,
        )
        with self._lock:
            if self._closed:
                return
            before = self.gate.ignored_stale
            d = self.gate.on_command(v, w, received, age, hold)
            if d is not None:
                self._apply(d)
            stale = self.gate.ignored_stale > before
        if stale:
            self.get_logger().warning(
                f"ignoring a command stamped {age:.2f} s ago (timeout {self.settings.cmd_timeout_s:g} s)",
                throttle_duration_sec=2.0,
            )

    def _on_estop(self, msg: Any) -> None:
        engaged = bool(msg.data)
        with self._lock:
            if self._closed:
                return
            self._estop_seen = True
            was = self.gate.estop
            d = self.gate.on_estop(engaged)
            if d is not None:
                self._apply(d)
        if engaged and not was:
            self.get_logger().warning("e-stop engaged: wheels zeroed until a release")
        elif was and not engaged:
            self.get_logger().info("e-stop released: waiting for the next command")

    def _watch(self) -> None:
        period = 1.0 / self.settings.watchdog_rate_hz
        while not self._halt.wait(period):
            with self._lock:
                if self._closed:
                    return
                d = self.gate.check(time.monotonic())
                if d is not None:
                    self._apply(d)
            if d is not None:
                self.get_logger().warning(
                    f"no command for {self.settings.cmd_timeout_s:g} s: wheels zeroed until the next one"
                )

    def report(self) -> Any:
        with self._lock:
            return motors_report(
                self.get_fully_qualified_name(),
                self._robot,
                self.gate,
                time.monotonic(),
                self.backend.throttles,
                self.backend.name,
                self._error,
            )

    def _publish_diagnostics(self) -> None:
        now_ns = int(self.get_clock().now().nanoseconds)
        self._diag_pub.publish(diagnostics_to_msg([self.report()], now_ns))

    # -- shutdown -------------------------------------------------------------------------------------

    def on_shutdown(self) -> None:
        """Zero the wheels and stop listening (called first on SIGINT/SIGTERM, context still valid)."""
        with self._lock:
            first = not self._closed
            if first:
                self._apply(self.gate.on_shutdown())
                self._closed = True
        self._halt.set()
        if first:
            self.get_logger().info("shutdown: wheels zeroed")

    def _zero_at_exit(self) -> None:
        with self._lock:
            self._closed = True
            self._apply(self.gate.on_shutdown())

    def destroy_node(self) -> None:
        try:
            self.on_shutdown()
            self._watchdog.join(timeout=1.0)
            with self._lock:
                self.backend.close()
            atexit.unregister(self._zero_at_exit)
        finally:
            super().destroy_node()
