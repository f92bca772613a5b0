"""The JetBot driver over real ROS 2: the ``jetbot-driver`` script with defaults, and the node in-process."""

from __future__ import annotations

import json
import math
import signal
import time
from typing import Any

import pytest

from formation_msgs_py import names
from formation_msgs_py.convert import path_from_arrays, plan_times_ns, pose_to_msg

from .conftest import Probe, Procs, script, wait_until

pytestmark = pytest.mark.ros

geometry_msgs = pytest.importorskip("geometry_msgs.msg")
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from std_msgs.msg import String  # noqa: E402


def line_path(t0: float, x0: float = 0.0, v: float = 0.2, n: int = 60, dt: float = 0.1) -> Path:
    """A plan along x at ``v`` from ``x0`` at ``t0`` (its header stamp: when it was made)."""
    import numpy as np

    times = plan_times_ns(t0, dt, n + 1)
    states = np.stack([x0 + v * dt * np.arange(n + 1), np.zeros(n + 1), np.zeros(n + 1)], axis=1)
    return path_from_arrays(times, states)


class FakeRobot:
    """Publishes the robot's pose (integrating the commands it sees) and, like a planner, a new plan from
    where the robot is every 0.5 s. Remembers the stamps of the last pose and plan it sent."""

    def __init__(self, probe: Probe, ns: str, cmd_type: type = Twist) -> None:
        self.probe = probe
        self.pose_pub = probe.publisher(PoseStamped, f"/{ns}/pose", names.POSE_QOS)
        self.plan_pub = probe.publisher(Path, f"/{ns}/plan", names.PLAN_QOS)
        self.cmds = probe.collect(cmd_type, f"/{ns}/cmd_vel", names.CMD_QOS)
        self.status = probe.collect(String, f"/{ns}/driver_status", names.DRIVER_STATUS_QOS)
        self.x = 0.0
        self.last_pose_stamp = 0.0
        self.last_plan_stamp = 0.0

    def run(self, seconds: float, poses: bool = True, plans: bool = True) -> None:
        end = time.monotonic() + seconds
        last_plan = -math.inf
        last = time.monotonic()
        while time.monotonic() < end:
            now = time.monotonic()
            self.x += self.last_v() * (now - last)
            last = now
            if plans and now - last_plan > 0.5:
                self.last_plan_stamp = self.probe.now()
                self.plan_pub.publish(line_path(self.last_plan_stamp, self.x))
                last_plan = now
            if poses:
                self.last_pose_stamp = self.probe.now()
                self.pose_pub.publish(pose_to_msg(self.x, 0.0, 0.0, t=self.last_pose_stamp))
            time.sleep(1 / 30)

    def matched(self) -> bool:
        return self.pose_pub.get_subscription_count() > 0 and self.plan_pub.get_subscription_count() > 0

    @staticmethod
    def _vw(m: Any) -> tuple[float, float]:
        tw = m.twist if hasattr(m, "twist") else m
        return float(tw.linear.x), float(tw.angular.z)

    def last_v(self) -> float:
        with self.probe.lock:
            return self._vw(self.cmds[-1][1])[0] if self.cmds else 0.0

    def moved_since(self, t_mono: float) -> bool:
        """A command with v > 0.05 m/s arrived after ``t_mono`` (monotonic)."""
        with self.probe.lock:
            return any(t >= t_mono and self._vw(m)[0] > 0.05 for t, m in self.cmds)

    def statuses(self) -> list[dict]:
        with self.probe.lock:
            return [json.loads(m.data) for _, m in self.status]

    def first_stop(self, reason: str, after: float) -> dict:
        """The first driver_status stamped after ``after`` (ROS time) that reports ``reason``."""
        return wait_until(
            lambda: next((s for s in self.statuses() if s["stamp"] > after and s["reason"] == reason), None),
            3.0,
            f"a {reason} status",
        )


def test_driver_script_with_defaults_follows_stops_on_pose_loss_and_on_sigterm(procs: Procs, probe: Probe):
    procs.start("driver", [script("jetbot-driver"), "--ros-args", "-r", "__ns:=/tbot"])
    robot = FakeRobot(probe, "tbot")
    wait_until(lambda: robot.status, 20.0, "the driver's first status")
    assert robot.statuses()[-1]["reason"] == "no_pose"
    # its status reaching us does not mean it has discovered our pose and plan publishers yet
    wait_until(robot.matched, 10.0, "the driver's pose and plan subscriptions")
    t = time.monotonic()
    robot.run(2.0)
    assert robot.moved_since(t + 1.0), "the driver does not follow a 0.2 m/s plan"
    assert any(s["state"] == "following" for s in robot.statuses())
    assert robot.x > 0.15
    # cut the poses (plans keep coming): the driver stops once its newest pose is 0.5 s old
    robot.run(1.5, poses=False)
    stop = robot.first_stop("pose_stale", robot.last_pose_stamp)
    latency = stop["stamp"] - robot.last_pose_stamp
    assert 0.5 - 1e-3 <= latency <= 1.0, f"stopped {latency:.2f} s after the last pose"
    assert stop["cmd"] == [0.0, 0.0] and robot.last_v() == 0.0
    # poses again: it resumes; then SIGTERM while moving: a last zero command, exit 0
    t = time.monotonic()
    robot.run(1.0)
    assert robot.moved_since(t)
    procs.send_signal("driver", signal.SIGTERM)
    assert procs.procs["driver"].wait(timeout=10.0) == 0
    wait_until(lambda: robot.statuses()[-1]["reason"] == "shutdown", 3.0, "the shutdown status")
    # the last zero command and the shutdown status travel on different topics: either may come first
    wait_until(lambda: robot.last_v() == 0.0, 3.0, "the last zero command")
    assert "zero velocity commanded" in procs.log("driver")


def test_driver_node_in_process_publishes_stamped_commands_and_zero_on_shutdown(probe: Probe):
    """The node object itself: TwistStamped commands, zero after shutdown (the motors are jetbot-motors').

    (Timing is judged with the driver in its own process below: here it shares the test's executor
    threads and interpreter with the probe, which says nothing about the driver's latency.)
    """
    from rclpy.parameter import Parameter

    from jetbot_driver.node import DriverNode

    node = DriverNode(
        namespace="sbot",
        context=probe.ctx,
        parameter_overrides=[
            Parameter("cmd_vel_stamped", value=True),
            Parameter("timeouts.plan_timeout_s", value=1.0),
            Parameter("control_rate_hz", value=25),  # an integer for a float parameter is fine
        ],
    )
    probe.add(node)
    assert node.settings.control_rate_hz == 25.0 and node.settings.timeouts.plan_timeout_s == 1.0
    robot = FakeRobot(probe, "sbot", TwistStamped)
    wait_until(robot.matched, 10.0, "the driver's pose and plan subscriptions")
    t = time.monotonic()
    robot.run(1.5)
    assert robot.moved_since(t)
    with probe.lock:
        m = robot.cmds[-1][1]
    assert m.header.frame_id == "base_link" and m.header.stamp.sec > 0
    node.on_shutdown()
    with probe.lock:
        n = len(robot.cmds)
    robot.run(0.3)
    assert robot.last_v() == 0.0  # after shutdown only zeros were sent (and then nothing)
    assert len(robot.cmds) >= n


def test_driver_script_stops_when_its_plan_ages(procs: Procs, probe: Probe):
    """Plans stop coming (poses continue): the driver keeps following until its plan is
    ``plan_timeout_s`` old, then commands zero, judged by the stamps of its own TwistStamped commands."""
    procs.start(
        "driver",
        [script("jetbot-driver"), "--ros-args", "-r", "__ns:=/sbot2", "-p", "cmd_vel_stamped:=true",
         "-p", "timeouts.plan_timeout_s:=1.0", "-p", "control_rate_hz:=25.0"],
    )  # fmt: skip
    robot = FakeRobot(probe, "sbot2", TwistStamped)
    wait_until(lambda: robot.status, 20.0, "the driver's first status")
    wait_until(robot.matched, 10.0, "the driver's pose and plan subscriptions")
    t = time.monotonic()
    robot.run(1.5)
    assert robot.moved_since(t)
    robot.run(1.8, plans=False)  # poses keep coming, the plan ages
    last = robot.last_plan_stamp

    def stamp(x: Any) -> float:
        return x.header.stamp.sec + 1e-9 * x.header.stamp.nanosec

    with probe.lock:
        after = [(stamp(x), x.twist.linear.x != 0.0 or x.twist.angular.z != 0.0) for _, x in robot.cmds]
    after = [(t, moving) for t, moving in after if t > last]
    assert any(moving for t, moving in after if t < last + 0.9), "it stopped following before the timeout"
    assert not any(moving for t, moving in after if t > last + 1.0 + 2 / 25), "still moving after the timeout"
    assert any(t > last + 1.0 for t, _ in after) and not after[-1][1]
    stop = robot.first_stop("plan_stale", last)  # and it says why
    assert stop["stamp"] - last >= 1.0 - 1e-3 and stop["cmd"] == [0.0, 0.0]
