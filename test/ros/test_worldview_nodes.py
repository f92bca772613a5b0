"""The web-view bridge and the floor projector over real ROS 2: they learn the robots from the status,
read the planner's markers, poses and plans, and show them (a Foxglove client; PNG frames)."""

from __future__ import annotations

import asyncio
import json
import math
import subprocess
import threading
import time

import cv2
import numpy as np
import pytest
import yaml

from formation_msgs_py import names
from formation_msgs_py.convert import markers_to_msg, path_from_arrays, plan_times_ns, pose_to_msg
from formation_msgs_py.markers import formation_markers

from .conftest import SEED4, Probe, ros_env, script, wait_until

pytestmark = pytest.mark.ros

pytest.importorskip("geometry_msgs.msg")
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402


class Lab:
    """Publishes what a planner would (status naming the robots, latched markers with goals, plans)
    and what a tracker would (poses at 20 Hz, stamped now)."""

    def __init__(self, probe: Probe) -> None:
        from formation_planner.scenario import load_scenario

        self.scen = scen = load_scenario(SEED4)
        self.probe = probe
        self.poses = {
            rid: (float(scen.starts[i, 0]), float(scen.starts[i, 1]), 0.5) for i, rid in enumerate(scen.ids)
        }
        a = scen.arena
        specs = formation_markers(
            (a.x_min, a.x_max, a.y_min, a.y_max),
            [o.vertices.tolist() for o in scen.obstacles],
            scen.ids,
            scen.radii.tolist(),
            {r.id: (r.goal[0], r.goal[1]) for r in scen.robots},
            None,
        )
        self.markers_pub = probe.publisher(MarkerArray, names.MARKERS_TOPIC, names.MARKERS_QOS)
        self.markers_pub.publish(markers_to_msg(specs, int(probe.now() * 1e9)))
        self.status_pub = probe.publisher(String, names.STATUS_TOPIC, names.STATUS_QOS)
        self.pose_pubs = {
            r: probe.publisher(PoseStamped, names.pose_topic(r), names.POSE_QOS) for r in scen.ids
        }
        self.plan_pubs = {r: probe.publisher(Path, names.plan_topic(r), names.PLAN_QOS) for r in scen.ids}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def plan_points(self, rid: str) -> np.ndarray:
        x, y, _ = self.poses[rid]
        i = self.scen.ids.index(rid)
        g = self.scen.robots[i].goal
        return np.column_stack([np.linspace(x, g[0], 6), np.linspace(y, g[1], 6), np.zeros(6)])

    def _run(self) -> None:
        k = 0
        while not self._stop.is_set():
            now = self.probe.now()
            ns = int(now * 1e9)
            st = {
                "schema": "formation_status/1",
                "state": "planning",
                "reason": "test",
                "robots": list(self.scen.ids),
            }
            self.status_pub.publish(String(data=json.dumps(st)))
            for rid, p in self.poses.items():
                self.pose_pubs[rid].publish(pose_to_msg(*p, stamp_ns=ns))
                if k % 5 == 0:
                    self.plan_pubs[rid].publish(
                        path_from_arrays(plan_times_ns(now, 0.2, 6), self.plan_points(rid))
                    )
            k += 1
            time.sleep(0.05)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)


def test_webview_node_streams_the_arena_obstacles_goals_and_robots(probe: Probe):
    from rclpy.parameter import Parameter

    from formation_planner.ros.webview import WebViewNode
    from formation_planner.webview_probe import collect, robots_in

    lab = Lab(probe)
    node = WebViewNode(
        context=probe.ctx,
        parameter_overrides=[Parameter("host", value="127.0.0.1"), Parameter("port", value=0)],
    )
    probe.add(node)
    try:
        url = f"ws://127.0.0.1:{node.server.port}"
        ids = set(lab.scen.ids)

        def complete():
            rec = asyncio.run(collect(url, seconds=1.0, min_scenes=1))
            sc = rec.scenes[-1][2] if rec.scenes else {}
            have = {e["id"] for e in sc.get("entities", [])}
            return sc if set(robots_in(sc)) == ids and {f"plan/{r}" for r in ids} <= have else None

        scene = wait_until(complete, 30.0, "a scene with every robot and plan")
        ents = {e["id"]: e for e in scene["entities"]}
        a = lab.scen.arena
        pts = {(p.get("x", 0.0), p.get("y", 0.0)) for p in ents["arena"]["lines"][0]["points"]}
        assert pts == {(a.x_min, a.y_min), (a.x_max, a.y_min), (a.x_max, a.y_max), (a.x_min, a.y_max)}
        obstacles = sorted(k for k in ents if k.startswith("obstacle/"))
        assert len(obstacles) == len(lab.scen.obstacles) > 0
        robots = robots_in(scene)
        for i, rid in enumerate(lab.scen.ids):
            assert robots[rid][:2] == pytest.approx(lab.poses[rid][:2], abs=1e-9)
            goal = ents[f"goal/{rid}"]["cylinders"][0]
            g = lab.scen.robots[i].goal
            assert (goal["pose"]["position"]["x"], goal["pose"]["position"]["y"]) == pytest.approx(
                (g[0], g[1])
            )
            assert goal["size"]["x"] == pytest.approx(2 * lab.scen.radii[i])
            last = ents[f"plan/{rid}"]["lines"][0]["points"][-1]
            assert (last.get("x", 0.0), last.get("y", 0.0)) == pytest.approx((g[0], g[1]))
        assert ents["status"]["texts"][0]["text"].startswith("planning: test")
    finally:
        lab.close()


def _homography_file(tmp_path) -> tuple[str, np.ndarray]:
    from floor_projector.synthetic import PinholeProjector
    from overhead_tracker.camera import CameraPose

    p = PinholeProjector(
        CameraPose.looking_down([0.0, 0.0, 3.2], yaw_rad=0.02), 1280, 720, 540.0, 640.0, 360.0
    )
    h = p.floor_to_projector()
    f = tmp_path / "PROJECTOR.yaml"
    f.write_text(yaml.safe_dump({"projector_width": 1280, "projector_height": 720, "homography": h.tolist()}))
    return str(f), h


def test_projector_node_headless_frames_show_obstacles_and_mask_robots(probe: Probe, tmp_path):
    from rclpy.parameter import Parameter

    from floor_projector.draw import FloorStyle
    from floor_projector.homography import FloorHomography
    from floor_projector.node import ProjectorNode

    hfile, h = _homography_file(tmp_path)
    hom = FloorHomography(h, 1280, 720)
    lab = Lab(probe)
    out = tmp_path / "frames"
    node = ProjectorNode(
        context=probe.ctx,
        parameter_overrides=[
            Parameter("homography_file", value=hfile),
            Parameter("headless_dir", value=str(out)),
            Parameter("rate_hz", value=10.0),
        ],
    )
    probe.add(node)

    def px(img, xy):
        uv, _ = hom.to_projector([xy])
        u, v = np.round(uv[0]).astype(int)
        return tuple(int(c) for c in img[v, u])

    try:
        obstacle = lab.scen.obstacles[0].vertices.mean(axis=0)
        rid = lab.scen.ids[0]

        def latest():
            files = sorted(out.glob("frame_*.png"))
            if len(files) < 2:
                return None
            img = cv2.imread(str(files[-2]))  # the newest may be half written
            ready = px(img, obstacle) == FloorStyle().obstacle_fill and px(img, lab.poses[rid][:2]) == (
                0,
                0,
                0,
            )
            plan = lab.plan_points(rid)
            mid = plan[3, :2]
            return (img,) if ready and px(img, mid) != (0, 0, 0) else None

        (img,) = wait_until(latest, 30.0, "a frame with the obstacle, a masked robot and its plan")
        assert img.shape == (720, 1280, 3)
        # the robot's plan starts under the robot: the mask hides it there
        x, y, _ = lab.poses[rid]
        r = float(lab.scen.radii[0])
        ring = [
            (x + 1.2 * r * math.cos(a), y + 1.2 * r * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 12)
        ]
        assert all(px(img, p) == (0, 0, 0) for p in ring)
    finally:
        lab.close()


def _one_line_exit_2(cmd: list[str]) -> str:
    p = subprocess.run(cmd, env=ros_env(), capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, p.stderr
    return lines[0]


def test_entry_scripts_refuse_bad_input_with_one_line(tmp_path):
    line = _one_line_exit_2(
        [script("formation-projector"), "--ros-args", "-p", f"homography_file:={tmp_path}/no.yaml"]
    )
    assert line.startswith("formation-projector: error: cannot read") and "no.yaml" in line
    line = _one_line_exit_2([script("formation-projector")])
    assert "homography_file is required" in line
    bad = tmp_path / "bad.yaml"
    bad.write_text("projector_width: 1280\nprojector_height: 720\nhomography: [[1, 0], [0, 1]]\n")
    line = _one_line_exit_2([script("formation-projector"), "--ros-args", "-p", f"homography_file:={bad}"])
    assert "homography must be 3 rows" in line
    from formation_planner.webview import SceneServer

    busy = SceneServer("127.0.0.1", 0)
    try:
        cmd = [script("formation-webview"), "--ros-args", "-p", "host:=127.0.0.1", "-p", f"port:={busy.port}"]
        line = _one_line_exit_2(cmd)
        assert line.startswith("formation-webview: error: cannot listen on 127.0.0.1:") and "in use" in line
    finally:
        busy.stop()
    line = _one_line_exit_2([script("formation-webview"), "--ros-args", "-p", "rate_hz:=0.0"])
    assert "rate_hz" in line


@pytest.mark.parametrize(
    ("name", "cls_path", "unset"),
    [
        ("webview", "formation_planner.ros.webview:WebViewSettings", set()),
        ("projector", "floor_projector.node:ProjectorNodeSettings", {"homography_file", "headless_dir"}),
    ],
)
def test_parameter_files_list_every_parameter_with_its_default(name, cls_path, unset):
    import importlib

    from formation_msgs_py.runtime import settings_parameters

    from .conftest import REPO

    mod, cls = cls_path.split(":")
    defaults = {k: v for k, (v, _) in settings_parameters(getattr(importlib.import_module(mod), cls)).items()}
    values = yaml.safe_load((REPO / "config" / "ros" / f"{name}.yaml").read_text())["/**"]["ros__parameters"]
    assert set(values) == set(defaults) - unset
    for k, v in values.items():
        assert v == defaults[k], f"{name}.yaml: {k} is {v!r}, the default is {defaults[k]!r}"
    assert all(defaults[k] is None for k in unset)


def test_webview_reads_its_parameter_file(procs):
    from .conftest import REPO

    procs.start(
        "webview",
        [script("formation-webview"), "--ros-args", "--params-file", str(REPO / "config/ros/webview.yaml"),
         "-p", "host:=127.0.0.1", "-p", "port:=0", "-p", "rate_hz:=12.5"],
    )  # fmt: skip
    wait_until(
        lambda: "Foxglove WebSocket server on 127.0.0.1:" in procs.log("webview"), 30.0, "the start-up line"
    )
    assert "12.5 Hz" in procs.log("webview")
    assert procs.stop("webview") == 0
