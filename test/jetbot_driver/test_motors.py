"""The motors node's decisions (jetbot_driver.motors) and the robot-side diagnostics levels
(jetbot_driver.health), without ROS."""

from __future__ import annotations

import math

import pytest

from formation_msgs_py.diagnostics import Level
from jetbot_driver.health import driver_report, motors_report
from jetbot_driver.motors import MotorDecision, MotorGate, MotorStop, estop_hold
from jetbot_driver.safety import StopReason


def test_a_command_drives_until_it_is_cmd_timeout_s_old_then_the_watchdog_zeroes_once():
    g = MotorGate(0.25)
    assert g.reason is MotorStop.NO_COMMAND and g.check(100.0) is None  # nothing to time out yet
    assert g.on_command(0.2, 0.5, 10.0) == MotorDecision(0.2, 0.5)
    assert g.reason is None
    assert g.check(10.25) is None  # exactly the timeout: still in force
    d = g.check(10.26)
    assert d == MotorDecision(0.0, 0.0, MotorStop.TIMEOUT) and d.zero
    assert g.check(10.5) is None and g.timeouts == 1  # zeroed once, not at every check
    assert g.on_command(0.1, 0.0, 11.0) == MotorDecision(0.1, 0.0)  # the next command drives again
    assert g.check(11.2) is None and g.command_age(11.2) == pytest.approx(0.2)


def test_zero_commands_keep_the_gate_fresh_too():
    g = MotorGate(0.25)
    for k in range(10):
        assert g.on_command(0.0, 0.0, 10.0 + 0.05 * k) is not None
        assert g.check(10.0 + 0.05 * k + 0.04) is None
    assert g.reason is None


def test_the_estop_zeroes_ignores_commands_and_a_release_waits_for_a_new_command():
    g = MotorGate(0.25)
    g.on_command(0.3, 0.0, 10.0)
    assert g.on_estop(True) == MotorDecision(0.0, 0.0, MotorStop.ESTOP)
    assert g.on_command(0.3, 0.0, 10.05) is None and g.on_command(0.3, 0.0, 10.1) is None
    assert g.ignored_estop == 2 and g.reason is MotorStop.ESTOP
    assert g.check(20.0) is None  # no timeout while stopped
    assert g.on_estop(True) == MotorDecision(0.0, 0.0, MotorStop.ESTOP)  # re-asserted
    assert g.on_estop(False) is None  # released: nothing to write, the wheels stay at zero
    assert g.reason is MotorStop.NO_COMMAND and g.command_age(30.0) is None
    assert g.check(30.0) is None
    assert g.on_command(0.1, 0.2, 30.1) == MotorDecision(0.1, 0.2)
    assert g.on_estop(False) is None and g.reason is None  # a release without a stop changes nothing


def test_stale_stamped_commands_are_ignored_and_non_finite_ones_zero():
    g = MotorGate(0.25)
    assert g.on_command(0.3, 0.0, 10.0, age=0.4) is None and g.ignored_stale == 1
    assert g.reason is MotorStop.NO_COMMAND
    assert g.on_command(0.3, 0.0, 10.0, age=0.05) == MotorDecision(0.3, 0.0)
    assert g.on_command(math.nan, 0.0, 10.1) == MotorDecision(0.0, 0.0)
    assert g.on_command(0.1, math.inf, 10.2) == MotorDecision(0.0, 0.0)


def test_shutdown_zeroes_and_nothing_drives_afterwards():
    g = MotorGate(0.25)
    g.on_command(0.3, 0.0, 10.0)
    assert g.on_shutdown() == MotorDecision(0.0, 0.0, MotorStop.SHUTDOWN)
    assert g.on_command(0.3, 0.0, 10.1) is None and g.on_estop(True) is None and g.check(99.0) is None


def test_after_start_commands_wait_until_the_estop_state_is_known():
    g = MotorGate(0.25)
    assert g.on_command(0.2, 0.0, 10.5, hold=True) is None and g.ignored_starting == 1
    assert g.reason is MotorStop.NO_COMMAND
    assert g.on_command(0.2, 0.0, 11.0) is not None
    # hold: the first second; then while a known e-stop publisher's latched value has not arrived
    assert estop_hold(0.5, False, 0, 1.0, 5.0) and not estop_hold(0.5, True, 0, 1.0, 5.0)
    assert not estop_hold(1.2, False, 0, 1.0, 5.0)
    assert estop_hold(3.0, False, 1, 1.0, 5.0) and not estop_hold(5.5, False, 1, 1.0, 5.0)
    assert not estop_hold(3.0, True, 1, 1.0, 5.0)


def test_a_gate_needs_a_positive_timeout():
    with pytest.raises(ValueError, match="cmd_timeout_s"):
        MotorGate(0.0)


def test_motors_report_levels():
    g = MotorGate(0.25)
    r = motors_report("/m/jetbot_motors", "m", g, 10.0, (0.0, 0.0), "motorkit")
    assert r.level is Level.STALE and r.hardware_id == "m" and r.name == "/m/jetbot_motors"
    g.on_command(0.2, 0.0, 10.0)
    r = motors_report("/m/jetbot_motors", "m", g, 10.1, (0.4, 0.4), "motorkit")
    assert r.level is Level.OK
    kv = dict(r.key_values())
    assert kv["command_age_s"] == "0.1" and kv["throttle_left"] == "0.4" and kv["estop"] == "false"
    g.check(10.5)
    r = motors_report("/m/jetbot_motors", "m", g, 10.5, (0.0, 0.0), "motorkit")
    assert r.level is Level.STALE and "no command for 0.50 s" in r.message
    g.on_estop(True)
    r = motors_report("/m/jetbot_motors", "m", g, 10.6, (0.0, 0.0), "motorkit")
    assert r.level is Level.WARN and dict(r.key_values())["estop"] == "true"
    r = motors_report("/m/jetbot_motors", "m", g, 10.6, (0.0, 0.0), "motorkit", error="OSError: [Errno 121]")
    assert r.level is Level.ERROR and "Errno 121" in r.message


@pytest.mark.parametrize(
    ("reason", "level"),
    [
        (None, Level.OK),
        (StopReason.PLAN_FINISHED, Level.OK),
        (StopReason.NO_PLAN, Level.OK),
        (StopReason.NO_POSE, Level.STALE),
        (StopReason.POSE_STALE, Level.STALE),
        (StopReason.PLAN_STALE, Level.WARN),
        (StopReason.ESTOP, Level.WARN),
        (StopReason.SHUTDOWN, Level.WARN),
    ],
)
def test_driver_report_levels(reason, level):
    status = {
        "state": "stopped" if reason else "following",
        "reason": None if reason is None else reason.value,
        "cmd": [0.25, -0.5],
        "pose_age_s": 0.03,
        "plan_age_s": 0.12,
        "plan_remaining_s": 2.0,
        "estop": reason is StopReason.ESTOP,
    }
    r = driver_report("/jetbot1/jetbot_driver", "jetbot1", status)
    assert r.level is level and r.hardware_id == "jetbot1"
    kv = dict(r.key_values())
    assert kv["stop_reason"] == (reason.value if reason else "none")
    assert (kv["cmd_v_mps"], kv["cmd_omega_radps"], kv["pose_age_s"]) == ("0.25", "-0.5", "0.03")


def test_every_stop_reason_has_a_driver_level():
    from jetbot_driver.health import _DRIVER_LEVELS

    assert {r.value for r in StopReason} | {None} == set(_DRIVER_LEVELS)
