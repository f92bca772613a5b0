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


def test_demo_with_the_synthetic_camera_sees_the_robots_only_through_the_tracker(tmp_path: Path):
    """--camera synthetic: the simulator publishes only ground truth; the planner gets the poses the
    tracker measures on rendered frames, and still brings the robots to their goals safely."""
    import yaml

    scen_file = tmp_path / "short.yaml"
    scen_file.write_text(
        yaml.safe_dump(
            {
                "name": "short",
                "arena": {"x": [-3.5, 3.5], "y": [-1.5, 1.5]},
                "robots": [
                    {"id": "jetbot1", "radius": 0.08, "start": [1.2, 0.41, 3.1416], "goal": [-0.6, 0.41]},
                    {"id": "jetbot2", "radius": 0.08, "start": [1.2, -0.14, 3.1416], "goal": [-0.6, -0.14]},
                ],
                "obstacles": [{"vertices": [[0.1, -0.5], [0.5, -0.5], [0.5, 0.2], [0.1, 0.2]]}],
                "d_min": 0.2,
            }
        )
    )
    out = tmp_path / "cam"
    r = subprocess.run(
        [
            script("formation-demo"),
            "--scenario",
            str(scen_file),
            "--out",
            str(out),
            "--camera",
            "synthetic",
            "--no-gif",
        ],
        env=ros_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    left = subprocess.run(["pgrep", "-f", str(out)], capture_output=True, text=True).stdout.strip()
    assert not left, f"processes left running: {left}"
    assert "tracker" in json.loads((out / "report.json").read_text())["ros"]["processes"]
    # the recorded poses are the tracker's estimates: close to the truth, but not equal to it
    with AnyReader([out / "run.mcap"]) as rd:
        stamps: dict[str, dict[int, tuple[float, float]]] = {"pose": {}, "ground_truth": {}}
        cons = [c for c in rd.connections if c.topic == "/jetbot1/pose" or c.topic == "/jetbot1/ground_truth"]
        for con, _, raw in rd.messages(connections=cons):
            m = rd.deserialize(raw, con.msgtype)
            key = "pose" if con.topic.endswith("/pose") else "ground_truth"
            ns = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            stamps[key][ns] = (m.pose.position.x, m.pose.position.y)
    common = sorted(set(stamps["pose"]) & set(stamps["ground_truth"]))
    assert len(common) > 50
    err = np.array([np.hypot(*np.subtract(stamps["pose"][k], stamps["ground_truth"][k])) for k in common])
    assert 0.0 < np.median(err) < 0.01
