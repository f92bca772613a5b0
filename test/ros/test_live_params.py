"""Parameters that behave: a live one set while a node runs takes effect, a read-only one or a bad value
is refused with the reason (over the nodes' parameter services, from ``formation-param`` and from
rclpy's parameter client)."""

from __future__ import annotations

import json
import subprocess
import time
from typing import Any

import pytest

from formation_msgs_py import names
from formation_msgs_py.convert import pose_to_msg

from .conftest import SEED4, Probe, Procs, ros_env, script, wait_until
from .test_driver_node import FakeRobot

pytestmark = pytest.mark.ros

pytest.importorskip("rclpy")
from geometry_msgs.msg import PoseStamped, Twist  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from std_msgs.msg import String  # noqa: E402


def param_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [script("formation-param"), *args], env=ros_env(), capture_output=True, text=True, timeout=60
    )


def test_driver_v_max_set_while_running_lowers_its_commands_and_read_only_or_bad_sets_are_refused(
    procs: Procs, probe: Probe
):
    procs.start("driver", [script("jetbot-driver"), "--ros-args", "-r", "__ns:=/lbot"])
    robot = FakeRobot(probe, "lbot")
    wait_until(lambda: robot.status, 20.0, "the driver's first status")
    wait_until(robot.matched, 10.0, "the driver's pose and plan subscriptions")
    node = "/lbot/jetbot_driver"

    def speeds(after: float) -> list[float]:
        with probe.lock:
            return [FakeRobot._vw(m)[0] for t, m in robot.cmds if t >= after]

    # a plan at 0.2 m/s from where the robot is, a robot that lags: commands up to v_max (0.3)
    t = time.monotonic()
    robot.run(2.0)
    assert max(speeds(t + 1.0)) > 0.15
    r = param_cli("set", node, "limits.v_max", "0.1")
    assert r.returncode == 0, r.stdout + r.stderr
    t = time.monotonic()
    robot.run(2.0)
    later = speeds(t + 0.2)  # commands in flight when the set was answered are older than this
    assert later and max(later) <= 0.1 + 1e-9, f"commands up to {max(later):.3f} m/s after v_max 0.1"
    assert max(later) > 0.05, "the robot stopped instead of following at the new limit"
    # read-only, out of range, wrong type: refused with the reason, nothing changes
    for args, why in [
        (("control_rate_hz", "5.0"), "read-only parameter: control_rate_hz"),
        (("limits.v_max", "-1"), "parameter limits.v_max must be > 0.0, got -1"),
        (("limits.v_max", "fast"), "parameter limits.v_max must be a number"),
        (("barrier.enabled", "false"), "read-only parameter: barrier.enabled"),
    ]:
        r = param_cli("set", node, *args)
        assert r.returncode == 1 and why in r.stderr, r.stdout + r.stderr
    r = param_cli("get", node, "limits.v_max", "control_rate_hz")
    assert r.returncode == 0 and "limits.v_max: 0.1  [live]" in r.stdout, r.stdout
    assert "control_rate_hz: 20.0  [read-only]" in r.stdout
    t = time.monotonic()
    robot.run(1.0)
    assert max(speeds(t + 0.2)) <= 0.1 + 1e-9
    assert "parameters set: limits.v_max=0.1" in procs.log("driver")


def test_formation_param_names_a_node_that_is_not_there():
    r = subprocess.run(
        [script("formation-param"), "get", "/nobody/here", "x", "--timeout", "2"],
        env=ros_env(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 3 and "no node /nobody/here answered" in r.stderr
    r = subprocess.run(
        [script("formation-param"), "set", "/n", "a"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2 and "NAME VALUE pairs" in r.stderr


def set_remote(probe: Probe, node: str, **values: Any) -> Any:
    """Set parameters of ``node`` through its parameter service (as a remote client does)."""
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(probe.node, node)
    assert client.wait_for_services(timeout_sec=10.0)
    fut = client.set_parameters_atomically(
        [Parameter(k.replace("__", "."), value=v) for k, v in values.items()]
    )
    wait_until(fut.done, 10.0, f"the answer of {node}")
    return fut.result().result


def test_motors_cmd_timeout_set_while_running_is_the_watchdogs_new_timeout(probe: Probe):
    from jetbot_driver.motors_node import MotorsNode

    motors = MotorsNode(
        namespace="/mbot",
        parameter_overrides=[Parameter("startup_hold_s", value=0.0), Parameter("estop_wait_s", value=0.0)],
        context=probe.ctx,
    )
    probe.add(motors)
    pub = probe.publisher(Twist, "/mbot/cmd_vel", names.CMD_QOS)
    wait_until(lambda: pub.get_subscription_count() > 0, 10.0, "the motors' subscription")

    def pulse() -> float:
        """One command; how long the wheels turned (watchdog zeroing), s."""
        msg = Twist()
        msg.linear.x = 0.2
        pub.publish(msg)
        wait_until(lambda: motors.backend.throttles != (0.0, 0.0), 5.0, "the wheels turning")
        t = time.monotonic()
        wait_until(lambda: motors.backend.throttles == (0.0, 0.0), 5.0, "the wheels zeroed")
        return time.monotonic() - t

    assert pulse() < 0.6  # the default 0.25 s (checked at 50 Hz)
    res = set_remote(probe, "/mbot/jetbot_motors", cmd_timeout_s=1.0)
    assert res.successful, res.reason
    assert 0.8 < pulse() < 2.0
    res = set_remote(probe, "/mbot/jetbot_motors", cmd_timeout_s=0.0)
    assert not res.successful and "parameter cmd_timeout_s must be > 0.0" in res.reason
    res = set_remote(probe, "/mbot/jetbot_motors", motors__backend="motorkit")
    assert not res.successful and "read-only" in res.reason
    assert motors.backend.name == "none"


def test_ccilq_planner_honours_its_time_limit_override_at_start_and_live(probe: Probe, tmp_path):
    """time_limit_s of a CCILQ planner is its replans' budget, in the deadline worker too: with 2 ms a
    warm replan says so (its set-up alone takes longer); set to 4 ms while running, the next ones say 4."""
    from formation_planner.ros.planner_node import PlannerNode
    from formation_planner.scenario import load_scenario

    scen = load_scenario(SEED4)
    node = PlannerNode(
        parameter_overrides=[
            Parameter("scenario_file", value=str(SEED4)),
            Parameter("planner", value="ccilq"),
            Parameter("time_limit_s", value=0.002),
            Parameter("use_scenario_goals", value=True),
            Parameter("goal_state_file", value=str(tmp_path / "goal.json")),
        ],
        context=probe.ctx,
    )
    probe.add(node)
    assert node.planner.shadow.settings.time_limit == 0.002
    statuses = probe.collect(String, names.STATUS_TOPIC, names.STATUS_QOS)
    pubs = {rid: probe.publisher(PoseStamped, names.pose_topic(rid), names.POSE_QOS) for rid in scen.ids}
    stop = {"now": False}

    def feed() -> None:
        while not stop["now"]:
            now = probe.now()
            for r, rid in enumerate(scen.ids):
                x, y, th = scen.starts[r]
                pubs[rid].publish(pose_to_msg(float(x), float(y), float(th), t=now))
            time.sleep(0.05)

    import threading

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()

    def replan_says(text: str, after: float) -> bool:
        with probe.lock:
            msgs = [json.loads(m.data) for t, m in statuses if t >= after]
        return any(text in ((s.get("replan") or {}).get("message") or "") for s in msgs)

    try:
        wait_until(lambda: replan_says("time limit 2 ms", 0.0), 60.0, "a replan cut at 2 ms")
        res = set_remote(probe, "/formation_planner", time_limit_s=0.004)
        assert res.successful, res.reason
        t = time.monotonic()
        wait_until(lambda: replan_says("time limit 4 ms", t), 30.0, "a replan cut at 4 ms")
        for values, why in [
            ({"deadline_s": 0.0}, "cannot switch between 0"),
            ({"scenario_file": "x.yaml"}, "read-only"),
            ({"safety_margin_m": 0.05}, "read-only"),
            ({"replan_rate_hz": 0.0}, "parameter replan_rate_hz must be > 0.0"),
        ]:
            res = set_remote(probe, "/formation_planner", **values)
            assert not res.successful and why in res.reason, res.reason
        res = set_remote(
            probe, "/formation_planner", pose_timeout_s=0.8, uncontrolled__threshold_multiple=4.0
        )
        assert res.successful, res.reason
        assert node.supervisor.settings.pose_timeout_s == 0.8
        assert node.supervisor.monitor.settings.threshold_multiple == 4.0
    finally:
        stop["now"] = True
        feeder.join(timeout=2.0)
        node.on_shutdown()


def test_tracker_thresholds_are_live_and_its_source_is_read_only(probe: Probe):
    from overhead_tracker.node import TrackerNode

    tracker = TrackerNode(
        namespace="/ptrk",
        parameter_overrides=[Parameter("source", value="synthetic"), Parameter("robots", value=["jetbot1"])],
        context=probe.ctx,
    )
    probe.add(tracker)
    res = set_remote(probe, "/ptrk/overhead_tracker", max_latency_ms=40.0, stale_after_s=5.0)
    assert res.successful, res.reason
    assert (
        tracker.config.max_latency_ms == 40.0 and tracker.config.stale_after_s == 5.0
    )  # what the next report uses
    for values, why in [
        ({"source": "device"}, "read-only"),
        ({"rate_hz": 5.0}, "read-only"),
        ({"stale_after_s": 0.0}, "parameter stale_after_s must be > 0"),
        ({"max_latency_ms": "slow"}, "parameter max_latency_ms must be a float"),
    ]:
        res = set_remote(probe, "/ptrk/overhead_tracker", **values)
        assert not res.successful and why in res.reason, res.reason
    assert tracker.config.max_latency_ms == 40.0 and tracker.config.source == "synthetic"
