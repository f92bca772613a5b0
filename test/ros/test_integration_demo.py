"""Seed scenario 4 over ROS 2: ``formation-demo`` runs the simulated lab, the planner and three drivers
as separate processes; the result is judged from the recorded poses, with our own geometry."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from formation_msgs_py import names
from formation_planner.geometry import signed_distance
from formation_planner.scenario import load_scenario

from .conftest import SEED4, ros_env, script

pytestmark = [pytest.mark.ros, pytest.mark.slow]

pytest.importorskip("rosbags.highlevel")
from rosbags.highlevel import AnyReader  # noqa: E402


def recorded_poses(bag: Path, ids) -> dict[str, np.ndarray]:
    """(stamp s, x, y) of every recorded /<id>/pose message."""
    out: dict[str, list] = {i: [] for i in ids}
    with AnyReader([bag]) as r:
        cons = [c for c in r.connections if c.topic in {names.pose_topic(i) for i in ids}]
        for con, _, raw in r.messages(connections=cons):
            m = r.deserialize(raw, con.msgtype)
            rid = con.topic.split("/")[1]
            out[rid].append(
                (m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, m.pose.position.x, m.pose.position.y)
            )
    return {k: np.array(sorted(v)) for k, v in out.items()}


def test_demo_brings_seed_4_to_its_goal_formation_without_collision(tmp_path: Path):
    scen = load_scenario(SEED4)
    out = tmp_path / "demo"
    r = subprocess.run(
        [script("formation-demo"), "--scenario", str(SEED4), "--out", str(out), "--no-gif"],
        env=ros_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "reached all goals: yes" in r.stdout
    left = subprocess.run(["pgrep", "-f", str(out)], capture_output=True, text=True).stdout.strip()
    assert not left, f"processes left running: {left}"
    report = json.loads((out / "report.json").read_text())
    assert report["ros"]["outcome"] == "goal_reached"
    assert all(code == 0 for code in report["ros"]["processes"].values()), report["ros"]["processes"]
    assert (out / "trajectories.png").stat().st_size > 10_000
    bag = out / "run.mcap"
    with AnyReader([bag]) as rd:
        have = {(c.topic, c.msgtype) for c in rd.connections if c.msgcount > 0}
    for rid in scen.ids:
        for kind, msgtype in (
            (names.POSE, names.POSE_TYPE),
            (names.PLAN, names.PLAN_TYPE),
            (names.CMD_VEL, names.TWIST_TYPE),
        ):
            assert (names.robot_topic(rid, kind), msgtype) in have
    # judge from the recorded poses (not from the report): final positions, obstacles, separation
    poses = recorded_poses(bag, scen.ids)
    t_start = max(p[0, 0] for p in poses.values())
    t_end = min(p[-1, 0] for p in poses.values())
    grid = np.arange(t_start, t_end, 0.01)
    xy = {
        i: np.stack([np.interp(grid, p[:, 0], p[:, 1]), np.interp(grid, p[:, 0], p[:, 2])], 1)
        for i, p in poses.items()
    }
    for rob in scen.robots:
        assert np.linalg.norm(xy[rob.id][-1] - np.array(rob.goal)) < 0.05, f"{rob.id} did not reach its goal"
        clear = min(float(signed_distance(xy[rob.id], o).min()) for o in scen.obstacles) - rob.radius
        assert clear > -0.002, f"{rob.id} entered an obstacle by {-clear * 1000:.1f} mm"
    ids = scen.ids
    dmin = min(
        float(np.linalg.norm(xy[a] - xy[b], axis=1).min()) for i, a in enumerate(ids) for b in ids[i + 1 :]
    )
    assert dmin >= scen.d_min - 0.005, f"robots came within {dmin:.3f} m"
