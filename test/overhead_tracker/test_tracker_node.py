"""The live node, run as ``overhead-tracker`` subprocesses in an isolated DDS domain.

Every test starts the entry script with ``--ros-args --params-file FILE -r __ns:=/<unique>`` in its own
process group and kills the group in ``finally``; ``ROS_DOMAIN_ID`` is derived from the pid (1..100)
and discovery is limited to localhost, for the node and for this process's listener.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import cv2
import pytest
import yaml
from tracker_testlib import VENV_BIN, Setup

from formation_planner.ros.demo import die_with_parent
from overhead_tracker.render import SceneRenderer

pytestmark = pytest.mark.ros

DOMAIN_ID = 1 + os.getpid() % 100
ROS_ENV = {"ROS_DOMAIN_ID": str(DOMAIN_ID), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


@pytest.fixture(scope="module")
def ros() -> Iterator[Any]:
    """An rclpy context in the isolated domain, and a listener node in it."""
    saved = {k: os.environ.get(k) for k in ROS_ENV}
    os.environ.update(ROS_ENV)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node(f"tracker_test_listener_{os.getpid()}", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class NodeProcess:
    """``overhead-tracker`` with a params file, in its own process group."""

    def __init__(self, tmp_path: Path, namespace: str, params: dict[str, Any]) -> None:
        self.namespace = namespace
        pfile = tmp_path / f"{namespace.strip('/')}_params.yaml"
        pfile.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}))
        self.log = tmp_path / f"{namespace.strip('/')}.log"
        self._log_fh = self.log.open("w")
        env = {**os.environ, **ROS_ENV}
        cmd = [
            str(VENV_BIN / "overhead-tracker"),
            "--ros-args",
            "--params-file",
            str(pfile),
            "-r",
            f"__ns:={namespace}",
        ]
        self.proc = subprocess.Popen(
            cmd,
            env=env,
            stdout=self._log_fh,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            preexec_fn=die_with_parent,  # a killed test run leaves no node behind
        )

    def stop(self) -> int | None:
        try:
            if self.proc.poll() is None:
                os.killpg(self.proc.pid, signal.SIGINT)
                try:
                    self.proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    os.killpg(self.proc.pid, signal.SIGKILL)
                    self.proc.wait(timeout=5)
        except ProcessLookupError:
            pass
        finally:
            self._log_fh.close()
        return self.proc.returncode


def _status_qos() -> Any:
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def _pose_qos() -> Any:
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)


def _spin_until(executor: Any, done: Callable[[], bool], timeout_s: float, proc: NodeProcess) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and not done():
        executor.spin_once(timeout_sec=0.05)
        if proc.proc.poll() is not None:
            raise AssertionError(f"node exited with {proc.proc.returncode}:\n{proc.log.read_text()}")


def _ns_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _yaw(q: Any) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


class Listener:
    """Collects ``<ns>/<id>/pose``, ``<ns>/tracker/status`` and this node's ``/diagnostics`` statuses."""

    def __init__(self, node: Any, namespace: str, robot_ids: list[str]) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped
        from std_msgs.msg import String

        self.node = node
        self.poses: dict[str, list[tuple[int, float, float, float, str]]] = {r: [] for r in robot_ids}
        self.status: list[dict[str, Any]] = []
        self.diagnostics: list[dict[str, Any]] = []
        me = f"{namespace}/overhead_tracker"

        def on_diag(msg: Any) -> None:
            for st in msg.status:
                if st.name == me:
                    self.diagnostics.append(
                        {
                            "level": st.level if isinstance(st.level, int) else bytes(st.level)[0],
                            "message": st.message,
                            "hardware_id": st.hardware_id,
                            "values": {kv.key: kv.value for kv in st.values},
                            "t": time.monotonic(),
                        }
                    )

        self.subs = [
            node.create_subscription(
                PoseStamped,
                f"{namespace}/{rid}/pose",
                lambda m, rid=rid: self.poses[rid].append(
                    (
                        _ns_ns(m.header.stamp),
                        m.pose.position.x,
                        m.pose.position.y,
                        _yaw(m.pose.orientation),
                        m.header.frame_id,
                    )
                ),
                _pose_qos(),
            )
            for rid in robot_ids
        ]
        self.subs.append(
            node.create_subscription(
                String,
                f"{namespace}/tracker/status",
                lambda m: self.status.append(json.loads(m.data)),
                _status_qos(),
            )
        )
        self.subs.append(node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, _status_qos()))

    def close(self) -> None:
        for s in self.subs:
            self.node.destroy_subscription(s)


def _frames_truth() -> list[dict[str, tuple[float, float, float]]]:
    """16 frames: jetbot1 drives along x; jetbot2 is there for the first 8 frames only."""
    out = []
    for k in range(16):
        poses = {"jetbot1": (-2.0 + 0.2 * k, 0.4, 0.1 * k)}
        if k < 8:
            poses["jetbot2"] = (1.5, -1.0 + 0.1 * k, -0.2 * k)
        out.append(poses)
    return out


def _base_params(small: Setup) -> dict[str, Any]:
    return {
        "camera_file": str(small.camera_file),
        "arena_file": str(small.arena_file),
        "robots_file": str(small.robots_file),
        "robots": ["jetbot1", "jetbot2"],
        "heartbeat_period_s": 0.3,
    }


def test_folder_playback_publishes_stamped_poses_and_drops_lost_robots(
    ros: Any, small: Setup, small_renderer: SceneRenderer, tmp_path: Path
) -> None:
    node, executor = ros
    truth = _frames_truth()
    folder = tmp_path / "frames"
    folder.mkdir()
    for k, poses in enumerate(truth):
        cv2.imwrite(str(folder / f"f_{k:02d}.png"), small_renderer.render(poses))
    ns = f"/trk_folder_{os.getpid()}"
    params = {
        **_base_params(small),
        "source": "folder",
        "image_glob": str(folder / "*.png"),
        "rate_hz": 15.0,
        "loop": True,
        "calibration_file": str(small.pose_file),
    }
    listener = Listener(node, ns, ["jetbot1", "jetbot2"])
    t_start = time.time_ns()
    proc = NodeProcess(tmp_path, ns, params)
    try:
        frame_stamps: dict[str, list[int]] = {}

        def enough() -> bool:
            for s in listener.status:
                if s.get("frame"):
                    frame_stamps.setdefault(s["frame"], [])
                    if s["stamp_ns"] not in frame_stamps[s["frame"]]:
                        frame_stamps[s["frame"]].append(s["stamp_ns"])
            return len(frame_stamps) == 16 and len(listener.poses["jetbot1"]) >= 20

        _spin_until(executor, enough, 25.0, proc)
        assert enough(), f"statuses for {sorted(frame_stamps)}; log:\n{proc.log.read_text()}"
    finally:
        rc = proc.stop()
        listener.close()
    assert rc == 0, proc.log.read_text()
    t_end = time.time_ns()
    frame_of = {st: name for name, sts in frame_stamps.items() for st in sts}
    statuses = [s for s in listener.status if s.get("frame")]
    assert all(s["camera_state"] == "streaming" and s["source"]["kind"] == "folder" for s in statuses)
    assert max(s["frame_rate_hz"] for s in statuses) > 5.0
    for rid in ("jetbot1", "jetbot2"):
        for stamp, x, y, th, frame_id in listener.poses[rid]:
            assert frame_id == "world"
            assert t_start <= stamp <= t_end  # stamped with the time the frame was grabbed
            name = frame_of.get(stamp)
            if name is None:
                continue  # its status was not received (best effort poses, reliable status: rare)
            k = int(name[2:4])
            assert rid in truth[k], f"{rid} pose published for frame {name}, where it is not in view"
            tx, ty, tth = truth[k][rid]
            assert math.hypot(x - tx, y - ty) < 0.005
            assert abs(math.remainder(th - tth, 2 * math.pi)) < math.radians(2)
    matched = [frame_of.get(p[0]) for p in listener.poses["jetbot1"]]
    assert sum(m is not None for m in matched) >= 16
    # Frames 8..15: jetbot2 is listed missing and gets no pose (stamps never match those frames).
    late = [s for s in statuses if int(s["frame"][2:4]) >= 8]
    assert late and all(
        s["missing"] == ["jetbot2"] and s["missing_reasons"]["jetbot2"] == "not_seen" for s in late
    )
    assert all(s["seen"] == ["jetbot1", "jetbot2"] for s in statuses if int(s["frame"][2:4]) < 8)
    late_stamps = {s["stamp_ns"] for s in late}
    assert not late_stamps & {p[0] for p in listener.poses["jetbot2"]}


def test_synthetic_camera_renders_ground_truth_and_keeps_its_stamps(
    ros: Any, small: Setup, tmp_path: Path
) -> None:
    from geometry_msgs.msg import PoseStamped

    from formation_msgs_py.names import POSE_QOS
    from formation_msgs_py.qos import profile

    node, executor = ros
    ns = f"/trk_synth_{os.getpid()}"
    params = {
        **_base_params(small),
        "source": "synthetic",
        "rate_hz": 30.0,
        "synthetic_camera_pose_file": str(small.pose_file),
        "ground_truth_timeout_s": 0.2,
    }
    pubs = {
        rid: node.create_publisher(PoseStamped, f"{ns}/{rid}/ground_truth", profile(POSE_QOS))
        for rid in ("jetbot1", "jetbot2")
    }
    listener = Listener(node, ns, ["jetbot1", "jetbot2"])
    sent: dict[str, dict[int, tuple[float, float, float]]] = {"jetbot1": {}, "jetbot2": {}}
    proc = NodeProcess(tmp_path, ns, params)
    try:
        _spin_until(
            executor, lambda: any(s["camera_state"] == "waiting" for s in listener.status), 20.0, proc
        )
        assert any(s["camera_state"] == "waiting" for s in listener.status), proc.log.read_text()
        sim_t0 = 1_000_000_000_000  # simulated time: 1000 s
        k = 0
        jetbot2_last = 0

        def publish_step() -> None:
            nonlocal k, jetbot2_last
            stamp = sim_t0 + k * 100_000_000  # 10 Hz simulated
            for rid, pose in (
                ("jetbot1", (-1.0 + 0.05 * k, 0.3, 0.05 * k)),
                ("jetbot2", (1.0, -0.5 + 0.03 * k, 2.0)),
            ):
                if rid == "jetbot2" and k >= 12:
                    continue  # jetbot2 leaves the simulation
                msg = PoseStamped()
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
                msg.header.frame_id = "world"
                msg.pose.position.x, msg.pose.position.y = pose[0], pose[1]
                msg.pose.orientation.z, msg.pose.orientation.w = math.sin(pose[2] / 2), math.cos(pose[2] / 2)
                pubs[rid].publish(msg)
                sent[rid][stamp] = pose
                if rid == "jetbot2":
                    jetbot2_last = stamp
            k += 1

        while k < 24:
            publish_step()
            _spin_until(executor, lambda: False, 0.1, proc)
        _spin_until(executor, lambda: False, 0.5, proc)
    finally:
        rc = proc.stop()
        listener.close()
        for p in pubs.values():
            node.destroy_publisher(p)
    assert rc == 0, proc.log.read_text()
    got1 = listener.poses["jetbot1"]
    assert len(got1) >= 12, proc.log.read_text()
    for stamp, x, y, th, _ in got1:
        assert stamp in sent["jetbot1"]  # stamped with the ground truth's stamp, not the render time
        tx, ty, tth = sent["jetbot1"][stamp]
        assert math.hypot(x - tx, y - ty) < 0.006
        assert abs(math.remainder(th - tth, 2 * math.pi)) < math.radians(2)
    got2 = listener.poses["jetbot2"]
    assert got2 and all(stamp <= jetbot2_last + 200_000_000 for stamp, *_ in got2)
    final = [s for s in listener.status if s.get("stamp_ns") and s["stamp_ns"] > jetbot2_last + 200_000_000]
    assert final and all("jetbot2" in s["missing"] and "jetbot1" in s["seen"] for s in final)
    # the synthetic camera says so: its intrinsics are the synthetic camera's, its stamps the truth's
    framed = [s for s in listener.status if s.get("frame")]
    assert all(
        s["intrinsics"]["source"] == "synthetic" and s["source"]["kind"] == "synthetic" for s in framed
    )
    assert all(s["stamp_source"] == "ground_truth" for s in framed)
    assert framed[-1]["intrinsics"]["file"] == str(small.camera_file)


def test_disconnected_camera_is_reported_and_retried(ros: Any, small: Setup, tmp_path: Path) -> None:
    node, executor = ros
    ns = f"/trk_dev_{os.getpid()}"
    params = {
        **_base_params(small),
        "source": "device",
        "device": str(tmp_path / "no_such_video_device"),
        "reconnect_initial_s": 0.1,
        "reconnect_max_s": 0.4,
        "calibration_file": str(small.pose_file),
    }
    listener = Listener(node, ns, ["jetbot1"])
    proc = NodeProcess(tmp_path, ns, params)
    try:

        def attempts() -> list[int]:
            return [
                s["source"]["reconnect_attempts"]
                for s in listener.status
                if s["camera_state"] == "disconnected"
            ]

        _spin_until(executor, lambda: len(attempts()) >= 4 and attempts()[-1] >= 3, 20.0, proc)
    finally:
        rc = proc.stop()
        listener.close()
    assert rc == 0
    a = attempts()
    assert len(a) >= 4 and a == sorted(a) and a[-1] > a[0], (a, proc.log.read_text())
    assert all(s["seen"] == [] and s["missing"] == ["jetbot1", "jetbot2"] for s in listener.status)
    assert "cannot open" in (listener.status[-1]["source"]["last_error"] or "")
    assert listener.poses["jetbot1"] == []
    errors = [d for d in listener.diagnostics if d["level"] == 2]  # ERROR
    assert errors and errors[-1]["message"].startswith("camera disconnected (cannot open"), (
        listener.diagnostics
    )
    assert errors[-1]["hardware_id"] == str(tmp_path / "no_such_video_device")


def test_image_topic_source_uses_the_header_stamp(
    ros: Any, small: Setup, small_renderer: SceneRenderer, tmp_path: Path
) -> None:
    from sensor_msgs.msg import Image

    from formation_msgs_py.names import IMAGE_QOS
    from formation_msgs_py.qos import profile
    from overhead_tracker.rosimage import image_to_fields

    node, executor = ros
    ns = f"/trk_topic_{os.getpid()}"
    params = {
        **_base_params(small),
        "source": "topic",
        "image_topic": "camera/image_raw",
        "calibration_file": str(small.pose_file),
    }
    pub = node.create_publisher(Image, f"{ns}/camera/image_raw", profile(IMAGE_QOS))
    listener = Listener(node, ns, ["jetbot1", "jetbot2"])
    imgs = [small_renderer.render({"jetbot1": (0.1 * k, 0.0, 0.0)}) for k in range(3)]
    proc = NodeProcess(tmp_path, ns, params)
    sent: dict[int, float] = {}
    try:
        _spin_until(executor, lambda: bool(listener.status), 20.0, proc)
        for k in range(30):
            img = cv2.cvtColor(imgs[k % 3], cv2.COLOR_GRAY2BGR)[:, :, ::-1] if k % 2 else imgs[k % 3]
            enc, h, w, step, data = image_to_fields(img)
            msg = Image(encoding="rgb8" if k % 2 else enc, height=h, width=w, step=step, data=data)
            stamp = 2_000_000_000_000 + k * 50_000_000
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
            pub.publish(msg)
            sent[stamp] = 0.1 * (k % 3)
            _spin_until(executor, lambda: False, 0.06, proc)
        _spin_until(executor, lambda: len(listener.poses["jetbot1"]) >= 10, 3.0, proc)
    finally:
        rc = proc.stop()
        listener.close()
        node.destroy_publisher(pub)
    assert rc == 0
    got = listener.poses["jetbot1"]
    assert len(got) >= 10, proc.log.read_text()
    for stamp, x, y, *_ in got:
        assert stamp in sent and abs(x - sent[stamp]) < 0.005 and abs(y) < 0.005
    assert listener.poses["jetbot2"] == []


def test_bad_parameter_exits_2_with_one_line(tmp_path: Path) -> None:
    env = {**os.environ, **ROS_ENV}
    proc = subprocess.run(
        [
            str(VENV_BIN / "overhead-tracker"),
            "--ros-args",
            "-p",
            "source:=webcam",
            "-r",
            f"__ns:=/trk_bad_{os.getpid()}",
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        start_new_session=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "overhead-tracker: error: parameter source must be one of "
        "['synthetic', 'device', 'video', 'folder', 'topic'], got 'webcam'"
    ]


def _run_script(*ros_args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, **ROS_ENV}
    return subprocess.run(
        [str(VENV_BIN / "overhead-tracker"), "--ros-args", *ros_args, "-r", f"__ns:=/trk_err_{os.getpid()}"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        start_new_session=True,
    )


def test_a_real_source_without_a_camera_file_is_an_error(small: Setup, tmp_path: Path) -> None:
    # -p device:=0 and rate_hz:=10 are integers on the command line: taken as the string and float
    proc = _run_script("-p", "source:=device", "-p", "device:=0", "-p", "rate_hz:=10")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    want = "overhead-tracker: error: parameter camera_file must be set for source=device: the camera's"
    assert len(lines) == 1 and lines[0].startswith(want), proc.stderr
    proc = _run_script(
        "-p", f"image_glob:={tmp_path}", "-p", "source:=folder", "-p", f"camera_file:={small.camera_file}"
    )
    assert proc.returncode == 2
    want = "overhead-tracker: error: parameter arena_file must be set for source=folder without a calibration"
    assert proc.stderr.strip().splitlines()[0].startswith(want), proc.stderr
    proc = _run_script()
    assert proc.returncode == 2 and "parameter source is not set" in proc.stderr


def test_an_unreadable_parameter_file_is_one_line(small: Setup, tmp_path: Path) -> None:
    binary = tmp_path / "camera.yaml"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)))
    for param, value, expected in (
        ("camera_file", binary, f"cannot read {binary}: not a text file (binary data, or not UTF-8)"),
        ("robots_file", tmp_path, f"parameter robots_file: {str(tmp_path)!r} is a directory, not a file"),
        (
            "arena_file",
            tmp_path / "nope.yaml",
            f"parameter arena_file: file {str(tmp_path / 'nope.yaml')!r} does not",
        ),
        ("settings_file", binary, f"cannot read {binary}: not a text file"),
    ):
        params = {
            "camera_file": str(small.camera_file),
            "calibration_file": str(small.pose_file),
            param: str(value),
        }
        args = [x for k, v in params.items() for x in ("-p", f"{k}:={v}")]
        proc = _run_script("-p", "source:=folder", "-p", f"image_glob:={tmp_path}", *args)
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert lines == [f"overhead-tracker: error: {expected}"] or (
            len(lines) == 1 and lines[0].startswith(f"overhead-tracker: error: {expected}")
        ), proc.stderr


def _camera_info(cam: Any, frame_id: str) -> Any:
    from sensor_msgs.msg import CameraInfo

    msg = CameraInfo()
    msg.header.frame_id = frame_id
    msg.width, msg.height = cam.width_px, cam.height_px
    msg.distortion_model = cam.distortion_model
    msg.d = [float(x) for x in cam.distortion]
    msg.k = [float(x) for x in cam.matrix]
    return msg


def test_camera_info_on_a_topic_gives_the_intrinsics(
    ros: Any, small: Setup, small_renderer: SceneRenderer, tmp_path: Path
) -> None:
    from sensor_msgs.msg import CameraInfo, Image

    from formation_msgs_py.names import IMAGE_QOS
    from formation_msgs_py.qos import profile
    from overhead_tracker.rosimage import image_to_fields

    node, executor = ros
    ns = f"/trk_info_{os.getpid()}"
    params = {
        "source": "topic",
        "image_topic": "camera/image_raw",
        "camera_info_topic": "camera/camera_info",
        "calibration_file": str(small.pose_file),
        "robots_file": str(small.robots_file),
        "robots": ["jetbot1", "jetbot2"],
        "heartbeat_period_s": 0.3,
    }
    img_pub = node.create_publisher(Image, f"{ns}/camera/image_raw", profile(IMAGE_QOS))
    info_pub = node.create_publisher(CameraInfo, f"{ns}/camera/camera_info", 10)
    listener = Listener(node, ns, ["jetbot1", "jetbot2"])
    imgs = [small_renderer.render({"jetbot1": (0.1 * k, 0.2, 0.0)}) for k in range(3)]
    proc = NodeProcess(tmp_path, ns, params)
    sent: dict[int, float] = {}

    def publish(k: int) -> None:
        enc, h, w, step, data = image_to_fields(imgs[k % 3])
        msg = Image(encoding=enc, height=h, width=w, step=step, data=data)
        stamp = 3_000_000_000_000 + k * 50_000_000
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        msg.header.frame_id = "overhead_cam"
        img_pub.publish(msg)
        sent[stamp] = 0.1 * (k % 3)
        _spin_until(executor, lambda: False, 0.06, proc)

    try:
        _spin_until(executor, lambda: bool(listener.status), 20.0, proc)
        for k in range(8):  # no CameraInfo yet: frames are reported, not tracked
            publish(k)
        _spin_until(executor, lambda: any(s.get("frame") for s in listener.status), 3.0, proc)
        before = [s for s in listener.status if s.get("frame")]
        for k in range(8, 40):
            info_pub.publish(_camera_info(small.camera, "overhead_cam"))
            publish(k)
        _spin_until(executor, lambda: len(listener.poses["jetbot1"]) >= 10, 3.0, proc)
    finally:
        rc = proc.stop()
        listener.close()
        node.destroy_publisher(img_pub)
        node.destroy_publisher(info_pub)
    assert rc == 0, proc.log.read_text()
    assert before, proc.log.read_text()
    assert all(s["missing_reasons"]["jetbot1"] == "no_intrinsics" for s in before)
    assert "waiting for sensor_msgs/CameraInfo on " + f"{ns}/camera/camera_info" in before[0]["error"]
    got = listener.poses["jetbot1"]
    assert len(got) >= 10, proc.log.read_text()
    for stamp, x, y, *_ in got:
        assert stamp in sent and abs(x - sent[stamp]) < 0.005 and abs(y - 0.2) < 0.005
    tracked = [s for s in listener.status if s.get("seen")]
    intr = tracked[-1]["intrinsics"]
    assert intr["source"] == "camera_info" and intr["camera_name"] == "overhead_cam"
    assert intr["topic"] == f"{ns}/camera/camera_info" and intr["received"] >= 1
    assert tracked[-1]["stamp_source"] == "header"


def test_diagnostics_warn_for_a_missing_robot_then_go_stale(
    ros: Any, small: Setup, small_renderer: SceneRenderer, tmp_path: Path
) -> None:
    """Images with jetbot1 only: WARN naming jetbot2; the images stop: STALE once stale_after_s passed."""
    from sensor_msgs.msg import Image

    from formation_msgs_py.names import IMAGE_QOS
    from formation_msgs_py.qos import profile
    from overhead_tracker.rosimage import image_to_fields

    node, executor = ros
    ns = f"/trk_diag_{os.getpid()}"
    params = {
        **_base_params(small),
        "source": "topic",
        "image_topic": "camera/image_raw",
        "calibration_file": str(small.pose_file),
        "diagnostics_period_s": 0.25,
        "stale_after_s": 0.8,
        "max_latency_ms": 60000.0,  # not what this test is about (a loaded machine can be slow)
    }
    pub = node.create_publisher(Image, f"{ns}/camera/image_raw", profile(IMAGE_QOS))
    enc, h, w, step, data = image_to_fields(small_renderer.render({"jetbot1": (0.3, 0.0, 0.0)}))
    listener = Listener(node, ns, ["jetbot1", "jetbot2"])
    proc = NodeProcess(tmp_path, ns, params)
    stopped_at = math.inf
    try:
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and sum(d["level"] == 1 for d in listener.diagnostics) < 3:
            msg = Image(encoding=enc, height=h, width=w, step=step, data=data)
            msg.header.stamp = node.get_clock().now().to_msg()
            pub.publish(msg)
            _spin_until(executor, lambda: False, 0.1, proc)
        stopped_at = time.monotonic()  # no image from now on
        _spin_until(
            executor,
            lambda: any(d["level"] == 3 and d["t"] > stopped_at for d in listener.diagnostics),
            10.0,
            proc,
        )
    finally:
        rc = proc.stop()
        listener.close()
        node.destroy_publisher(pub)
    assert rc == 0, proc.log.read_text()
    d = listener.diagnostics
    warn = [x for x in d if x["level"] == 1]
    assert warn, (d, proc.log.read_text())
    assert warn[0]["message"] == "1 of 2 robots not seen: jetbot2"
    v = warn[-1]["values"]
    assert v["robots_missing"] == "[jetbot2]" and v["robots_seen"] == "[jetbot1]"
    assert v["source"] == "topic" and v["intrinsics_source"] == "file" and float(v["frame_rate_hz"]) > 1.0
    assert float(v["latency_ms_median"]) >= 0.0 and v["intrinsics"] == str(small.camera_file)
    assert v["stamp_source"] == "header"
    assert all(x["hardware_id"] == f"{ns}/camera/image_raw" for x in d)
    stale = [x for x in d if x["level"] == 3 and x["t"] > stopped_at]
    assert stale, d
    assert stale[0]["message"].startswith("no frame for ") and "(camera streaming)" in stale[0]["message"]
    assert float(stale[0]["values"]["seconds_since_frame"]) > 0.8  # stale only once stale_after_s passed
    assert stale[0]["values"]["robots_missing"] == "[jetbot1, jetbot2]"
