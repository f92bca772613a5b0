"""Typed goals over ROS 2: a ``PoseStamped`` on ``/formation/goal_pose`` (what RViz's and Foxglove's
"2D Goal Pose" tools publish) moves the formation there; invalid ones are rejected with a reason in
``/formation/status``; a JSON shape goal changes the shape the next goal pose places. Separate processes:
the simulator, the planner and three drivers on a short scenario."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from formation_msgs_py import names

from .conftest import Probe, Procs, script, wait_until

pytestmark = [pytest.mark.ros, pytest.mark.slow]

pytest.importorskip("rclpy")
from geometry_msgs.msg import PoseStamped  # noqa: E402
from std_msgs.msg import String  # noqa: E402

IDS = ["jetbot1", "jetbot2", "jetbot3"]
OBSTACLE = [[0.1, -0.5], [0.5, -0.5], [0.5, 0.2], [0.1, 0.2]]


def short_scenario(path: Path) -> Path:
    path.write_text(
        yaml.safe_dump(
            {
                "name": "goal_pose",
                "arena": {"x": [-3.5, 3.5], "y": [-1.5, 1.5]},
                "robots": [
                    {"id": "jetbot1", "radius": 0.08, "start": [1.2, 0.41, 0.0], "goal": [1.0, 0.41]},
                    {"id": "jetbot2", "radius": 0.08, "start": [1.2, -0.14, 0.0], "goal": [1.0, -0.14]},
                    {"id": "jetbot3", "radius": 0.08, "start": [1.7, 0.14, 0.0], "goal": [1.5, 0.14]},
                ],
                "obstacles": [{"vertices": OBSTACLE}],
                "d_min": 0.2,
            }
        )
    )
    return path


def v_slots(cx: float, cy: float, heading: float, d: float) -> np.ndarray:
    """Our own V for three robots: the leader ahead, the other two behind at 45 degrees to either side,
    centred on their mean, turned to ``heading``."""
    pts = np.array(
        [[0.0, 0.0], [-d * math.sqrt(0.5), d * math.sqrt(0.5)], [-d * math.sqrt(0.5), -d * math.sqrt(0.5)]]
    )
    pts -= pts.mean(axis=0)
    c, s = math.cos(heading), math.sin(heading)
    return pts @ np.array([[c, s], [-s, c]]) + [cx, cy]


def triangle_slots(cx: float, cy: float, heading: float, d: float) -> np.ndarray:
    """Our own triangle for three robots: the apex ahead, equilateral with side ``d``."""
    h = d * math.sqrt(3) / 2
    pts = np.array([[0.0, 0.0], [-h, d / 2], [-h, -d / 2]])
    pts -= pts.mean(axis=0)
    c, s = math.cos(heading), math.sin(heading)
    return pts @ np.array([[c, s], [-s, c]]) + [cx, cy]


def same_points(a: np.ndarray, b: np.ndarray, tol: float = 1e-6) -> bool:
    return all(np.min(np.linalg.norm(b - p, axis=1)) < tol for p in a) and len(a) == len(b)


def test_goal_poses_move_the_formation_and_invalid_ones_are_rejected_with_a_reason(
    procs: Procs, probe: Probe, tmp_path: Path
):
    scen = short_scenario(tmp_path / "short.yaml")
    procs.start("sim", [script("formation-sim-node"), "--ros-args", "-p", f"scenario_file:={scen}"])
    procs.start(
        "planner",
        [
            script("formation-planner"),
            "--ros-args",
            "-p",
            f"scenario_file:={scen}",
            "-p",
            "restore_goal:=false",
        ],
    )
    for rid in IDS:
        procs.start(f"driver_{rid}", [script("jetbot-driver"), "--ros-args", "-r", f"__ns:=/{rid}"])
    statuses = probe.collect(String, names.STATUS_TOPIC, names.STATUS_QOS)
    poses = {r: probe.collect(PoseStamped, names.pose_topic(r), names.POSE_QOS) for r in IDS}
    goal_pose = probe.publisher(PoseStamped, names.GOAL_POSE_TOPIC, names.GOAL_POSE_QOS)
    goal_json = probe.publisher(String, names.GOAL_TOPIC, names.GOAL_QOS)

    def last_status() -> dict:
        with probe.lock:
            return json.loads(statuses[-1][1].data) if statuses else {}

    wait_until(
        lambda: last_status().get("state") == "waiting_for_goal", 90.0, "the planner waiting for a goal"
    )
    wait_until(lambda: goal_pose.get_subscription_count() > 0, 20.0, "the planner's goal-pose subscription")
    sent = [0]

    def send(x: float, y: float, yaw: float, frame: str = "world", tilt: float = 0.0) -> str:
        sent[0] += 1
        msg = PoseStamped()
        msg.header.frame_id = frame
        msg.header.stamp.sec, msg.header.stamp.nanosec = 100 + sent[0], 5
        msg.pose.position.x, msg.pose.position.y = x, y
        msg.pose.orientation.x = math.sin(tilt / 2)
        msg.pose.orientation.z = math.sin(yaw / 2) * math.cos(tilt / 2)
        msg.pose.orientation.w = math.cos(yaw / 2) * math.cos(tilt / 2)
        goal_pose.publish(msg)
        return f"goal_pose@{100 + sent[0]}.000000005"

    def answer(gid: str) -> dict:
        def find():
            st = last_status()
            if (st.get("goal") or {}).get("id") == gid:
                return {"accepted": st["goal"]}
            if (st.get("last_rejection") or {}).get("id") == gid:
                return {"rejected": st["last_rejection"]["reason"]}
            return None

        return wait_until(find, 15.0, f"the planner's answer to {gid}")

    for args, why in [
        ((5.0, 0.0, 0.0), "centre (5.000, 0.000) is outside the arena"),
        ((0.3, -0.15, 0.0), "inside obstacle 0"),
        ((2.3, 0.1, 0.0, "map"), "goal pose in frame 'map', not 'world'"),
        ((float("nan"), 0.1, 0.0), "goal pose position.x is nan"),
        ((2.3, 0.1, 0.0, "world", 0.8), "tilts 46 degrees"),
    ]:
        got = answer(send(*args))
        assert "rejected" in got and why in got["rejected"], (args, got)
    assert last_status()["state"] == "waiting_for_goal"  # nothing was taken into force
    # a valid one: the default shape (V, 0.55 m) centred at the pose, facing its heading
    gid = send(2.3, 0.1, 0.0)
    got = answer(gid)
    assert (
        "accepted" in got and got["accepted"]["source"] == "goal_pose" and got["accepted"]["kind"] == "shape"
    )
    want = v_slots(2.3, 0.1, 0.0, 0.55)
    goals = np.array([got["accepted"]["goals"][r] for r in IDS])
    assert same_points(goals, want), (goals, want)
    wait_until(
        lambda: last_status().get("state") == "goal_reached" and last_status()["goal"]["id"] == gid,
        90.0,
        "the formation at the goal pose",
    )
    time.sleep(0.5)
    with probe.lock:
        final = np.array([[poses[r][-1][1].pose.position.x, poses[r][-1][1].pose.position.y] for r in IDS])
    assert np.allclose(final, goals, atol=0.05), final  # the measured poses, not the planner's word
    # a JSON shape goal sets the shape of the next goal pose (the goal_pose.* parameters)
    goal_json.publish(
        String(
            data=json.dumps(
                {"shape": "triangle", "centre": [2.3, 0.1], "heading": 0.0, "spacing": 0.5, "id": "tri"}
            )
        )
    )
    wait_until(lambda: (last_status().get("goal") or {}).get("id") == "tri", 15.0, "the JSON triangle goal")
    gid = send(1.9, 0.3, math.pi / 2)
    got = answer(gid)
    assert "accepted" in got, got
    goals = np.array([got["accepted"]["goals"][r] for r in IDS])
    assert same_points(goals, triangle_slots(1.9, 0.3, math.pi / 2, 0.5)), goals
