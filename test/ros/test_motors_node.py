"""``jetbot-motors`` over real ROS 2 with a fake motor HAT (test/ros/fakehat), and ``jetbot-motors-off``.

The processes drive ``adafruit_motorkit.MotorKit`` from test/ros/fakehat, which logs every throttle it is
given with the machine's monotonic clock: what the wheels would do is read from that log, independently
of what the node says about itself.
"""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from formation_msgs_py import names
from formation_msgs_py.diagnostics import Level

from .conftest import Probe, Procs, ros_env, script, wait_until

pytestmark = pytest.mark.ros

pytest.importorskip("geometry_msgs.msg")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import Twist  # noqa: E402
from std_msgs.msg import Bool  # noqa: E402

FAKEHAT = Path(__file__).resolve().parent / "fakehat"
TIMEOUT = 0.25  # cmd_timeout_s, the default


def hat_env(log: Path, **extra: str) -> dict[str, str]:
    path = os.pathsep.join([str(FAKEHAT), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return {"PYTHONPATH": path, "FAKE_HAT_LOG": str(log), **extra}


class Hat:
    """The fake HAT's log: ``(monotonic s, channel, throttle)`` of every write."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def writes(self) -> list[tuple[float, int, float | None]]:
        if not self.path.exists():
            return []
        out = []
        for line in self.path.read_text().splitlines():
            t, ch, v = line.split()
            if ch != "open":
                out.append((float(t), int(ch), None if v == "None" else float(v)))
        return out

    def moving_writes(
        self, since: float, until: float = float("inf")
    ) -> list[tuple[float, int, float | None]]:
        return [w for w in self.writes() if since <= w[0] < until and w[2] not in (0.0, None)]

    def first_zero(self, since: float) -> float | None:
        """When both wheels were last set to zero together after ``since`` (first such time)."""
        zeros: dict[int, float] = {}
        for t, ch, v in self.writes():
            if t >= since and v == 0.0 and ch in (1, 2):
                zeros.setdefault(ch, t)
        return max(zeros.values()) if len(zeros) == 2 else None

    def last(self) -> dict[int, float | None]:
        out: dict[int, float | None] = {}
        for _, ch, v in self.writes():
            out[ch] = v
        return out


class Sender:
    """Publishes ``Twist`` commands at 20 Hz on a background thread (like the driver does)."""

    def __init__(self, probe: Probe, ns: str) -> None:
        self.pub = probe.publisher(Twist, f"/{ns}/cmd_vel", names.CMD_QOS)
        self.v = 0.0
        self.w = 0.0
        self.on = True
        self.last_sent = 0.0
        self._halt = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._halt.wait(0.05):
            if self.on:
                msg = Twist()
                msg.linear.x = self.v
                msg.angular.z = self.w
                self.pub.publish(msg)
                self.last_sent = time.monotonic()

    def pause(self) -> float:
        """Stop sending; returns the monotonic time of the last command sent."""
        self.on = False
        time.sleep(0.06)
        return self.last_sent

    def close(self) -> None:
        self._halt.set()
        self._thread.join(timeout=1.0)


def start_motors(procs: Procs, ns: str, log: Path, *params: str) -> subprocess.Popen[bytes]:
    return procs.start(
        "motors",
        [
            script("jetbot-motors"),
            "--ros-args",
            "-r",
            f"__ns:=/{ns}",
            "-p",
            "motors.backend:=motorkit",
            *params,
        ],
        **hat_env(log),
    )


def ready(procs: Procs, sender: Sender) -> None:
    wait_until(lambda: "motors /" in procs.log("motors"), 20.0, "the motors node's start-up line")
    wait_until(
        lambda: sender.pub.get_subscription_count() > 0, 10.0, "the motors node's cmd_vel subscription"
    )


def test_the_wheels_follow_commands_and_are_zeroed_when_they_stop_for_cmd_timeout_s(
    procs: Procs, probe: Probe, tmp_path: Path
):
    hat = Hat(tmp_path / "hat.log")
    start_motors(procs, "mbot", hat.path)
    sender = Sender(probe, "mbot")
    try:
        ready(procs, sender)
        assert hat.last() == {1: 0.0, 2: 0.0}  # zero on start
        sender.v = 0.2
        t0 = time.monotonic()
        wait_until(lambda: hat.moving_writes(t0), 5.0, "the wheels to turn")
        time.sleep(1.0)
        t_last = sender.pause()
        time.sleep(1.0)
        t_zero = hat.first_zero(t_last)
        assert t_zero is not None, f"the wheels were never zeroed: {hat.last()}"
        # the last command arrived after it was sent: the zero comes at least cmd_timeout_s later
        assert TIMEOUT - 0.01 <= t_zero - t_last <= 0.6, f"zeroed {t_zero - t_last:.3f} s after"
        assert not hat.moving_writes(t_zero), "the wheels turned again without a command"
        assert hat.last() == {1: 0.0, 2: 0.0}
        assert "wheels zeroed until the next one" in procs.log("motors")
        t1 = time.monotonic()
        sender.on = True  # the next command drives them again
        wait_until(lambda: hat.moving_writes(t1), 5.0, "the wheels to turn again")
        left, right = hat.last()[1], hat.last()[2]
        assert left is not None and right is not None and left > 0 and right > 0
    finally:
        sender.close()


def test_the_estop_zeroes_the_wheels_while_commands_keep_coming_even_for_a_late_joiner(
    procs: Procs, probe: Probe, tmp_path: Path
):
    hat = Hat(tmp_path / "hat.log")
    estop = probe.publisher(Bool, names.ESTOP_TOPIC, names.ESTOP_QOS)
    diags = probe.collect(DiagnosticArray, names.DIAGNOSTICS_TOPIC, names.DIAGNOSTICS_QOS)
    estop.publish(Bool(data=True))  # a stop stands before the motors node starts
    # the start-up hold covers the discovery of the stop's publisher (seconds on a loaded machine)
    start_motors(procs, "ebot", hat.path, "-p", "estop_wait_s:=15.0", "-p", "startup_hold_s:=5.0")
    sender = Sender(probe, "ebot")

    def levels() -> list[tuple[float, int, dict[str, str]]]:
        with probe.lock:
            msgs = list(diags)
        return [
            (t, s.level[0], {kv.key: kv.value for kv in s.values})
            for t, m in msgs
            for s in m.status
            if s.hardware_id == "ebot" and s.name == "/ebot/jetbot_motors"
        ]

    try:
        sender.v = 0.2
        ready(procs, sender)
        time.sleep(1.0)
        assert not hat.moving_writes(0.0), "a late-joining motors node ignored the standing stop"
        wait_until(lambda: any(lv == Level.WARN and kv["estop"] == "true" for _, lv, kv in levels()), 5.0,
                   "a WARN diagnostics report with the e-stop")  # fmt: skip
        t_rel = time.monotonic()
        estop.publish(Bool(data=False))
        wait_until(lambda: hat.moving_writes(t_rel), 3.0, "the wheels to turn after the release")
        wait_until(lambda: any(t > t_rel and lv == Level.OK for t, lv, _ in levels()), 5.0, "an OK report")
        t_stop = time.monotonic()
        estop.publish(Bool(data=True))
        time.sleep(1.0)  # commands keep coming
        t_zero = hat.first_zero(t_stop)
        assert t_zero is not None and t_zero - t_stop <= 0.3, "the e-stop did not zero the wheels"
        assert not hat.moving_writes(t_zero), "a command drove the wheels during the e-stop"
        t_rel = time.monotonic()
        estop.publish(Bool(data=False))
        wait_until(lambda: hat.moving_writes(t_rel), 3.0, "the wheels to turn after the second release")
        assert "e-stop engaged" in procs.log("motors") and "e-stop released" in procs.log("motors")
    finally:
        sender.close()


def test_sigterm_zeroes_the_wheels_and_exits_0(procs: Procs, probe: Probe, tmp_path: Path):
    hat = Hat(tmp_path / "hat.log")
    p = start_motors(procs, "tbot", hat.path)
    sender = Sender(probe, "tbot")
    try:
        sender.v = 0.25
        ready(procs, sender)
        wait_until(lambda: hat.moving_writes(0.0), 5.0, "the wheels to turn")
        t = time.monotonic()
        procs.send_signal("motors", signal.SIGTERM)
        assert p.wait(timeout=10.0) == 0
        assert hat.first_zero(t) is not None and hat.last() == {1: 0.0, 2: 0.0}
        assert "shutdown: wheels zeroed" in procs.log("motors")
    finally:
        sender.close()


def test_after_a_sigkill_the_hat_keeps_turning_until_jetbot_motors_off(
    procs: Procs, probe: Probe, tmp_path: Path
):
    hat = Hat(tmp_path / "hat.log")
    p = start_motors(procs, "kbot", hat.path)
    sender = Sender(probe, "kbot")
    try:
        sender.v = 0.25
        ready(procs, sender)
        wait_until(lambda: hat.moving_writes(0.0), 5.0, "the wheels to turn")
        procs.send_signal("motors", signal.SIGKILL)
        p.wait(timeout=10.0)
        last = hat.last()
        assert last[1] not in (0.0, None), "the fake HAT should hold its last throttle, as the real one does"
        env = ros_env(**hat_env(hat.path))
        r = subprocess.run([script("jetbot-motors-off")], env=env, capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        assert hat.last() == {1: 0.0, 2: 0.0, 3: 0.0, 4: 0.0}
        assert "channels [1, 2, 3, 4] at throttle 0" in r.stdout
    finally:
        sender.close()


def test_jetbot_motors_off_errors_are_one_line(tmp_path: Path):
    env = ros_env(**hat_env(tmp_path / "hat.log", FAKE_HAT_MISSING="1"))
    r = subprocess.run([script("jetbot-motors-off")], env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "cannot open the motor HAT at I2C address 0x60" in r.stderr
    assert "Traceback" not in r.stderr
    r = subprocess.run(
        [script("jetbot-motors-off"), "--i2c-address", "0x99"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "outside 0..127" in r.stderr


class RecordingBackend:
    name = "recording"

    def __init__(self) -> None:
        self.throttles = (0.0, 0.0)
        self.calls: list[tuple[float, str]] = []

    def drive(self, v: float, omega: float) -> None:
        self.throttles = (v, v)
        self.calls.append((time.monotonic(), "drive"))

    def stop(self) -> None:
        self.throttles = (0.0, 0.0)
        self.calls.append((time.monotonic(), "stop"))

    def close(self) -> None:
        self.stop()


def test_the_timeout_runs_on_its_own_thread_even_when_no_executor_spins_the_node(probe: Probe):
    """The node is never added to an executor (as if its executor were stuck): the watchdog still zeroes."""
    from rclpy.parameter import Parameter

    from jetbot_driver.motors_node import MotorsNode

    backend: Any = RecordingBackend()
    node = MotorsNode(
        namespace="wbot",
        context=probe.ctx,
        backend=backend,
        parameter_overrides=[Parameter("startup_hold_s", value=0.0)],
    )
    try:
        msg = Twist()
        msg.linear.x = 0.2
        node._on_cmd(msg)  # as the (now stuck) executor delivered it
        t_cmd = time.monotonic()
        assert backend.calls[-1][1] == "drive"
        time.sleep(0.6)
        stops = [t for t, c in backend.calls if c == "stop" and t > t_cmd]
        assert stops and TIMEOUT <= stops[0] - t_cmd <= TIMEOUT + 0.2
        assert node.report().level is Level.STALE
    finally:
        node.destroy_node()
    assert backend.calls[-1][1] == "stop"
