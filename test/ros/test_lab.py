"""``formation-lab --simulate``: the one-command bring-up with simulated JetBots reaches seed scenario 4,
brings back a planner killed with SIGKILL (its goal resumed from its state file), and stops everything
on Ctrl-C with the robots stopped. Judged from the poses and commands this test receives itself."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from formation_msgs_py import names
from formation_planner.geometry import signed_distance
from formation_planner.scenario import load_scenario

from .conftest import DOMAIN_ID, REPO, SEED4, Probe, Procs, ros_env, script, wait_until

pytestmark = [pytest.mark.ros, pytest.mark.slow]

pytest.importorskip("rclpy")
from geometry_msgs.msg import PoseStamped, Twist  # noqa: E402
from std_msgs.msg import String  # noqa: E402


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def test_formation_lab_reaches_seed_4_and_restarts_a_killed_planner(
    procs: Procs, probe: Probe, tmp_path: Path
):
    scen = load_scenario(SEED4)
    ids = list(scen.ids)
    logs = tmp_path / "lab_logs"
    cfg = tmp_path / "lab.yaml"
    cfg.write_text(
        f"scenario_file: {SEED4}\n"
        "planner: {params_file: config/ros/planner.yaml}\n"
        f"recorder: {{out: {tmp_path / 'run.mcap'}}}\n"
        "restart: {initial_backoff_s: 1.0}\n"
    )
    statuses = probe.collect(String, names.STATUS_TOPIC, names.STATUS_QOS)
    poses = {r: probe.collect(PoseStamped, names.pose_topic(r), names.POSE_QOS) for r in ids}
    cmds = {r: probe.collect(Twist, names.cmd_vel_topic(r), names.CMD_QOS) for r in ids}
    drivers = {r: probe.collect(String, names.driver_status_topic(r), names.DRIVER_STATUS_QOS) for r in ids}
    lab = procs.start(
        "lab",
        [script("formation-lab"), "--config", str(cfg), "--simulate", "--domain-id", str(DOMAIN_ID),
         "--logs", str(logs)],
    )  # fmt: skip
    events = logs / "supervisor.log"

    def status(pred) -> dict | None:
        with probe.lock:
            msgs = [json.loads(m.data) for _, m in statuses]
        return next((s for s in reversed(msgs) if pred(s)), None)

    def started(name: str, start: int) -> int:
        text = events.read_text() if events.exists() else ""
        m = re.search(rf"{name}: started \(pid (\d+), start {start}\)", text)
        return int(m.group(1)) if m else 0

    wait_until(
        lambda: status(lambda s: s["state"] == "waiting_for_goal"), 120.0, "the lab waiting for a goal"
    )
    assert started("planner", 1) and started("recorder", 1) and started("motors_jetbot3", 1)
    # the goal from formation-goal, which exits once it is accepted: its publisher is gone afterwards
    r = subprocess.run(
        [script("formation-goal"), "--scenario", str(SEED4), "--id", "lab-goal", "--timeout", "30"],
        env=ros_env(),
        capture_output=True,
        text=True,
        timeout=90,
        cwd=REPO,
    )
    assert r.returncode == 0, r.stdout + r.stderr

    def xy(rid: str) -> np.ndarray:
        with probe.lock:
            return np.array([[m.pose.position.x, m.pose.position.y] for _, m in poses[rid]])

    start = {rid: xy(rid)[-1] for rid in ids}
    wait_until(
        lambda: all(np.linalg.norm(xy(rid)[-1] - start[rid]) > 0.5 for rid in ids),
        60.0,
        "every robot 0.5 m on",
    )
    # kill -9 the planner: no stop plan; the drivers stop on their plan timeout; it comes back
    first = started("planner", 1)
    os.kill(first, signal.SIGKILL)
    t_kill = time.monotonic()
    wait_until(lambda: started("planner", 2), 30.0, "the planner started again")
    text = events.read_text()
    assert "planner: killed by SIGKILL after" in text and "restarting in 1 s (restart 1 in a row)" in text
    assert not pid_alive(first)
    restored = wait_until(
        lambda: status(lambda s: (s.get("goal") or {}).get("source") == "state file"),
        60.0,
        "the goal restored",
    )
    assert restored["goal"]["id"] == "lab-goal"
    with probe.lock:
        stopped = {rid: [json.loads(m.data)["reason"] for t, m in drivers[rid] if t > t_kill] for rid in ids}
    assert all({"plan_stale", "plan_finished"} & set(v) for v in stopped.values()), stopped
    reached = wait_until(
        lambda: status(
            lambda s: s["state"] == "goal_reached" and (s.get("goal") or {}).get("id") == "lab-goal"
        ),
        120.0,
        "the goal reached after the restart",
    )
    assert reached["goal"]["source"] == "state file"
    time.sleep(1.0)
    # judge from the poses received here: final positions, obstacles, separation
    for rob in scen.robots:
        p = xy(rob.id)
        assert np.linalg.norm(p[-1] - np.array(rob.goal)) < 0.05, f"{rob.id} ended at {p[-1]}"
        clear = min(float(signed_distance(p, o).min()) for o in scen.obstacles) - rob.radius
        # the project's collision rule (README, acceptance checks): a body more than 5 mm inside
        assert clear > -0.005, f"{rob.id} entered an obstacle by {-clear * 1000:.1f} mm"
    with probe.lock:
        stamped = {
            rid: np.array(
                [[m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, m.pose.position.x, m.pose.position.y]
                 for _, m in poses[rid]]
            )
            for rid in ids
        }  # fmt: skip
    t0 = max(v[0, 0] for v in stamped.values())
    t1 = min(v[-1, 0] for v in stamped.values())
    grid = np.arange(t0, t1, 0.02)
    track = {
        r: np.stack([np.interp(grid, v[:, 0], v[:, 1]), np.interp(grid, v[:, 0], v[:, 2])], 1)
        for r, v in stamped.items()
    }
    dmin = min(
        float(np.linalg.norm(track[a] - track[b], axis=1).min())
        for i, a in enumerate(ids)
        for b in ids[i + 1 :]
    )
    assert dmin >= scen.d_min - 0.005, f"robots came within {dmin:.3f} m"
    # Ctrl-C: every child stops in order, the robots' last commands are zero, nothing is left
    pids = [int(p) for p in re.findall(r"started \(pid (\d+)", events.read_text())]
    procs.send_signal("lab", signal.SIGINT)
    assert lab.wait(timeout=60.0) == 0
    text = events.read_text()
    assert "SIGINT: stopping every process" in text
    line = [ln for ln in text.splitlines() if " stopped: " in ln][-1]
    assert all(
        f"{n} exit 0" in line for n in ("planner", "recorder", "sim", "driver_jetbot1", "motors_jetbot1")
    )
    time.sleep(0.5)
    with probe.lock:
        last = {rid: (cmds[rid][-1][1].linear.x, cmds[rid][-1][1].angular.z) for rid in ids}
    assert all(v == (0.0, 0.0) for v in last.values()), last
    assert not [p for p in pids if pid_alive(p)], "children left running"
    assert (logs / "planner.log").read_text().count("start 2 of planner") == 1
    assert (tmp_path / "run.mcap").exists()
