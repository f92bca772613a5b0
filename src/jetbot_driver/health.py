"""The robot-side nodes' ``/diagnostics`` reports, decided without ROS (pure).

:func:`driver_report` rates a driver from its status mapping (:meth:`jetbot_driver.core.DriverCore.status`);
:func:`motors_report` rates a motors node from its :class:`~jetbot_driver.motors.MotorGate`. Levels:

=========  =====================================================================================
level      driver                                     motors
=========  =====================================================================================
OK         following its plan, at the end of its      commands arriving (zeros included)
           plan, or waiting for a first plan
WARN       e-stop engaged, plan stale (the planner    e-stop engaged
           stopped?), shutting down
STALE      no pose, or the newest pose is too old     no command yet, or none for cmd_timeout_s
           (the camera lost the robot?)               (the driver stopped?): wheels zeroed
ERROR      --                                         writing to the motors failed
=========  =====================================================================================

``name`` is the node's fully qualified name (``/jetbot1/jetbot_driver``), ``hardware_id`` the robot id.
"""

from __future__ import annotations

from collections.abc import Mapping

from formation_msgs_py.diagnostics import DiagnosticReport, Level

from .motors import MotorGate, MotorStop
from .safety import StopReason

_DRIVER_LEVELS: dict[str | None, tuple[Level, str]] = {
    None: (Level.OK, "following the plan"),
    StopReason.PLAN_FINISHED.value: (Level.OK, "plan finished: at rest"),
    StopReason.NO_PLAN.value: (Level.OK, "waiting for a plan"),
    StopReason.NO_POSE.value: (Level.STALE, "no pose yet: stopped"),
    StopReason.POSE_STALE.value: (Level.STALE, "pose too old (camera lost the robot?): stopped"),
    StopReason.PLAN_STALE.value: (Level.WARN, "plan too old (planner stopped?): stopped"),
    StopReason.ESTOP.value: (Level.WARN, "e-stop engaged: stopped until released"),
    StopReason.SHUTDOWN.value: (Level.WARN, "shutting down: stopped"),
    StopReason.STARTING.value: (Level.OK, "starting: stopped until the e-stop's state is known"),
}


def driver_report(name: str, robot_id: str, status: Mapping[str, object]) -> DiagnosticReport:
    """The driver's report from its ``driver_status`` mapping (``reason``, ``cmd``, ages, ``estop``)."""
    reason = status.get("reason")
    level, message = _DRIVER_LEVELS.get(
        reason if isinstance(reason, str) or reason is None else str(reason),
        (Level.WARN, f"stopped: {reason}"),
    )
    values = {
        "stop_reason": reason if reason is not None else "none",
        "cmd_v_mps": _pair(status.get("cmd"))[0],
        "cmd_omega_radps": _pair(status.get("cmd"))[1],
        "pose_age_s": status.get("pose_age_s"),
        "plan_age_s": status.get("plan_age_s"),
        "plan_remaining_s": status.get("plan_remaining_s"),
        "estop": bool(status.get("estop", False)),
    }
    return DiagnosticReport(name, robot_id, level, message, values)


def _pair(v: object) -> tuple[object, object]:
    if isinstance(v, (list, tuple)) and len(v) == 2:
        return v[0], v[1]
    return None, None


def motors_report(
    name: str,
    robot_id: str,
    gate: MotorGate,
    now: float,
    throttles: tuple[float, float],
    backend: str,
    error: str | None = None,
) -> DiagnosticReport:
    """The motors node's report at ``now`` (the gate's clock, s); ``error``: the last failed write."""
    age = gate.command_age(now)
    if error is not None:
        level, message = Level.ERROR, f"motor write failed: {error}"
    elif gate.reason is MotorStop.ESTOP:
        level, message = Level.WARN, "e-stop engaged: wheels zeroed until released"
    elif gate.reason is MotorStop.TIMEOUT:
        level, message = (
            Level.STALE,
            f"no command for {age:.2f} s (timeout {gate.cmd_timeout_s:g} s): wheels zeroed",
        )
    elif gate.reason is MotorStop.NO_COMMAND:
        level, message = Level.STALE, "no command yet: wheels at zero"
    elif gate.reason is MotorStop.SHUTDOWN:
        level, message = Level.WARN, "shutting down: wheels zeroed"
    else:
        level, message = Level.OK, "following cmd_vel"
    values = {
        "command_age_s": age,
        "cmd_timeout_s": gate.cmd_timeout_s,
        "cmd_v_mps": gate.last_cmd[0],
        "cmd_omega_radps": gate.last_cmd[1],
        "throttle_left": throttles[0],
        "throttle_right": throttles[1],
        "estop": gate.estop,
        "stop_reason": gate.reason.value if gate.reason is not None else "none",
        "timeouts": gate.timeouts,
        "ignored_during_estop": gate.ignored_estop,
        "ignored_stale": gate.ignored_stale,
        "ignored_starting": gate.ignored_starting,
        "backend": backend,
    }
    return DiagnosticReport(name, robot_id, level, message, values)
