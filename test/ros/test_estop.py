"""The e-stop of a single driver (a late joiner sees a standing stop), its diagnostics, and the
``formation-estop`` command."""

from __future__ import annotations

import re
import subprocess
import time

import pytest

from formation_msgs_py import names
from formation_msgs_py.diagnostics import Level

from .conftest import Probe, Procs, ros_env, script, wait_until
from .test_driver_node import FakeRobot

pytestmark = pytest.mark.ros

pytest.importorskip("geometry_msgs.msg")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from std_msgs.msg import Bool  # noqa: E402


def test_a_driver_started_during_a_standing_stop_stays_stopped_until_the_release(procs: Procs, probe: Probe):
    estop = probe.publisher(Bool, names.ESTOP_TOPIC, names.ESTOP_QOS)
    diags = probe.collect(DiagnosticArray, names.DIAGNOSTICS_TOPIC, names.DIAGNOSTICS_QOS)
    estop.publish(Bool(data=True))
    # the start-up hold covers the discovery of the stop's publisher, which takes seconds on a loaded
    # machine (the defaults, 1 s and 3 s, are for a lab's quiet network)
    procs.start(
        "driver",
        [
            script("jetbot-driver"),
            "--ros-args",
            "-r",
            "__ns:=/xbot",
            "-p",
            "estop_wait_s:=15.0",
            "-p",
            "startup_hold_s:=5.0",
        ],
    )
    robot = FakeRobot(probe, "xbot")
    wait_until(lambda: robot.status, 20.0, "the driver's first status")
    wait_until(robot.matched, 10.0, "the driver's pose and plan subscriptions")
    t = time.monotonic()
    robot.run(1.5)  # poses and plans keep coming
    assert not robot.moved_since(t), "a driver that started during the stop drove"
    assert robot.statuses()[-1]["reason"] == "estop" and robot.statuses()[-1]["estop"] is True

    def reports(level: Level) -> list:
        with probe.lock:
            msgs = [m for _, m in diags]
        return [s for m in msgs for s in m.status if s.name == "/xbot/jetbot_driver" and s.level[0] == level]

    wait_until(lambda: reports(Level.WARN), 3.0, "the driver's WARN diagnostics")
    w = reports(Level.WARN)[-1]
    assert w.hardware_id == "xbot" and "e-stop" in w.message
    assert {kv.key: kv.value for kv in w.values}["stop_reason"] == "estop"
    estop.publish(Bool(data=False))
    t = time.monotonic()
    robot.run(1.5)
    assert robot.moved_since(t), "the release did not let the driver follow its plan"
    wait_until(lambda: reports(Level.OK), 3.0, "the driver's OK diagnostics")


def test_formation_estop_engages_releases_and_a_holder_exits_on_a_release(probe: Probe):
    seen = probe.collect(Bool, names.ESTOP_TOPIC, names.ESTOP_QOS)
    env = ros_env()

    def run(*args: str) -> subprocess.CompletedProcess[str]:
        cmd = [script("formation-estop"), *args, "--timeout", "15"]  # discovery on a loaded machine
        return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60)

    r = run("--once")
    # (nodes of an earlier test may linger in the DDS graph until their lease ends: count at least 1)
    assert r.returncode == 0 and re.search(
        r"e-stop engaged on /formation/estop: [1-9]\d* node\(s\) ack", r.stdout
    ), r
    wait_until(lambda: seen and seen[-1][1].data is True, 10.0, "the stop at the probe")
    r = run("--release")
    if r.returncode == 3 and "no node subscribed" in r.stderr:
        # seen once in the suite on this 2-core machine: the new process's DDS participant did not
        # discover the probe within 15 s (the release is published either way); a second process does
        r = run("--release")
    assert r.returncode == 0 and "e-stop released" in r.stdout, r
    wait_until(lambda: seen[-1][1].data is False, 10.0, "the release at the probe")
    holder = subprocess.Popen(
        [script("formation-estop")], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    try:
        wait_until(lambda: seen[-1][1].data is True, 20.0, "the holder's stop")
        time.sleep(1.5)
        assert holder.poll() is None, f"the holder exited on its own: {holder.communicate()[0]}"
        r = run("--release")
        assert r.returncode == 0, r
        out, _ = holder.communicate(timeout=15.0)
        assert holder.returncode == 0 and "released by another publisher" in out, out
    finally:
        if holder.poll() is None:
            holder.kill()
            holder.wait()


def test_formation_estop_says_when_nobody_listens_and_refuses_bad_arguments():
    env = ros_env(ROS_DOMAIN_ID="101")  # an empty domain
    r = subprocess.run(
        [script("formation-estop"), "--once", "--timeout", "1"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 3 and "no node subscribed" in r.stderr
    r = subprocess.run(
        [script("formation-estop"), "--timeout", "-1"], env=env, capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2 and "--timeout must be > 0" in r.stderr and "Traceback" not in r.stderr


def test_formation_estop_console_stops_and_releases_on_each_line(probe: Probe):
    seen = probe.collect(Bool, names.ESTOP_TOPIC, names.ESTOP_QOS)
    con = subprocess.Popen(
        [script("formation-estop"), "--console", "--timeout", "20"],
        env=ros_env(),
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    assert con.stdin is not None and con.stdout is not None
    try:
        assert re.search(r"ready, [1-9]\d* node\(s\) subscribed", con.stdout.readline())
        assert not seen, "the console published before it was told to"
        con.stdin.write("\n")
        con.stdin.flush()
        assert "e-stop ENGAGED: " in con.stdout.readline()
        wait_until(lambda: seen and seen[-1][1].data is True, 10.0, "the stop")
        con.stdin.write("bogus\nr\n")
        con.stdin.flush()
        assert "unknown command 'bogus'" in con.stdout.readline()
        assert "e-stop released" in con.stdout.readline()
        wait_until(lambda: seen[-1][1].data is False, 10.0, "the release")
        con.stdin.write("q\n")
        con.stdin.flush()
        assert con.wait(timeout=15.0) == 0
    finally:
        if con.poll() is None:
            con.kill()
            con.wait()
