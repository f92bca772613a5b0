"""The live tracker as an rclpy node (this module and the entry script are the only ones importing rclpy).

Topics (names from :mod:`formation_msgs_py.names`, relative so that ``-r __ns:=/lab`` moves them all):

=================================  ==========================  ======================================
topic                              type                        direction
=================================  ==========================  ======================================
``<id>/pose``                      geometry_msgs/PoseStamped   published for robots seen in a frame,
                                                               frame ``world``, stamped at capture
``tracker/status``                 std_msgs/String (JSON)      published every frame + heartbeat
``/diagnostics``                   diagnostic_msgs/            1 Hz: level, message, frame rate,
                                   DiagnosticArray             latency, robots missing, intrinsics
``tracker/image``                  sensor_msgs/Image (bgr8)    published if ``publish_image``
``formation/obstacles``            visualization_msgs/         per frame, when robots.yaml has markers
                                   MarkerArray                 of kind ``obstacle``: each one seen, a
                                                               moving disc (overhead_tracker.obstacles)
``<id>/ground_truth``              geometry_msgs/PoseStamped   subscribed (``source=synthetic``)
``image_topic`` parameter          sensor_msgs/Image           subscribed (``source=topic``)
``camera_info_topic`` parameter    sensor_msgs/CameraInfo      subscribed if set: the intrinsics
=================================  ==========================  ======================================

Publishers use the QoS of ``names`` (poses best effort, status reliable + transient local, image best
effort, diagnostics reliable); subscriptions use the same settings with VOLATILE durability, which
matches any publisher. ``/diagnostics`` is absolute (one topic for the whole lab, as in ROS); its status
is named by the node's fully qualified name, with the camera as ``hardware_id``.

Intrinsics: ``camera_file``, or the latest ``sensor_msgs/CameraInfo`` on ``camera_info_topic`` (frames
that come before the first one are reported and not tracked; a changed one rebuilds the tracker), or,
only with ``source:=synthetic``, the synthetic camera's file. The status's ``intrinsics`` says which.

Threads: detection runs in its own thread (:meth:`TrackerNode._run`), which reads the source,
tracks and publishes; a device (and a folder or video played at a rate) is read by a
:class:`~overhead_tracker.sources.FrameGrabber` thread that keeps the newest frame only; subscription
callbacks only hand data over (newest wins), and the heartbeat and diagnostics timers have their own
callback group, so none of them ever waits for a detection. A robot that is not seen in a frame gets
no pose for that frame (never a stale one) and is listed as missing in the status.

Entry points
------------
:class:`TrackerNode`
    ``TrackerNode(namespace="", parameter_overrides=None)``; its parameters are the fields of
    :class:`~overhead_tracker.live_config.LiveConfig`.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import threading
import time
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import String

from formation_msgs_py import names
from formation_msgs_py.convert import diagnostics_to_msg, obstacles_to_msg
from formation_msgs_py.qos import profile

from .calibration import load_camera_pose
from .camera import CameraModel, camera_from_camera_info, load_camera
from .exceptions import ConfigError, ImageError, TrackerError
from .inputs import Inputs, Layout, load_layout, require_floor_markers, with_camera
from .live_config import LiveConfig, SourceKind, required_file, resolve_file
from .obstacles import ObstacleTracker, obstacle_updates
from .overlay import draw_tracking
from .render import SceneRenderer
from .rosimage import image_from_fields, image_to_fields
from .settings import ImageEffects
from .sources import (
    CaptureTiming,
    Frame,
    FrameGrabber,
    FrameSource,
    ImageFolderSource,
    LatestFrameSlot,
    ReconnectSettings,
    StampSource,
    SyntheticCamera,
    VideoCaptureSource,
)
from .status import RateMeter, RollingStats, frame_status, heartbeat_status, tracker_report
from .tracker import Tracker

#: Node name (the namespace comes from the constructor or ``-r __ns:=...``).
NODE_NAME = "overhead_tracker"

#: Parameters that may be set while the tracker runs (the diagnostics thresholds, the annotated image's
#: rate); every other one is read-only (the source, the files, the synthetic camera: set at start-up).
LIVE_PARAMETERS = frozenset({"max_latency_ms", "stale_after_s", "image_rate_hz"})


def _parameter_value(name: str, tp: type, v: Any) -> Any:
    """A declared or set value as the field's type (``-p rate_hz:=10`` is a float, ``-p device:=0`` a
    string); raises ConfigError naming the parameter for anything else."""
    if tp is tuple:
        return tuple(str(x) for x in (v or ()))
    if tp is float and isinstance(v, int) and not isinstance(v, bool):
        v = float(v)
    if tp is str and isinstance(v, int) and not isinstance(v, bool):
        v = str(v)  # -p device:=0
    if not isinstance(v, tp) or (tp is not bool and isinstance(v, bool)):
        raise ConfigError(f"parameter {name} must be a {tp.__name__}, got {v!r}")
    return v


def _stamp(ns: int) -> Time:
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Heading (rotation about z) of a quaternion, rad."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class TrackerNode(Node):
    """Overhead-camera tracker node.

    Parameters
    ----------
    namespace : str
        Node namespace ('' for the global one; ``-r __ns:=...`` overrides it).
    parameter_overrides : list of rclpy Parameter, optional
        Parameter values (tests); otherwise ``--ros-args -p`` / ``--params-file``.
    **kwargs
        Passed to ``rclpy.node.Node`` (e.g. ``context``).

    Raises
    ------
    TrackerError
        For bad parameters or input files (one-line message naming the parameter or key).
    """

    def __init__(
        self, namespace: str = "", parameter_overrides: list[Parameter] | None = None, **kwargs: Any
    ) -> None:
        super().__init__(NODE_NAME, namespace=namespace, parameter_overrides=parameter_overrides, **kwargs)
        self.config = self._read_parameters()
        cfg = self.config
        kind = cfg.kind
        self.layout: Layout = load_layout(
            required_file(cfg.arena_file, "arena.yaml", "arena_file"),
            resolve_file(cfg.robots_file, "robots.yaml", "robots_file"),
            resolve_file(cfg.settings_file, None, "settings_file"),
            cfg.robots,
        )
        self._calibration_path = resolve_file(cfg.calibration_file, None, "calibration_file")
        if self._calibration_path is None:
            require_floor_markers(
                self.layout.arena,
                self.layout.settings.calibration,
                f"arena_file {cfg.arena_file or 'arena.yaml'}",
            )
        self.robot_ids = self.layout.robots.ids
        self._sizes = {r.robot_id: r.marker_size_m for r in self.layout.robots.robots}
        self._heights = {r.robot_id: r.marker_height_m for r in self.layout.robots.robots}
        self._intr_lock = threading.Lock()
        self._pending_camera: CameraModel | str | None = None  # from a CameraInfo callback
        self._camera_info_count = 0
        self.inputs: Inputs | None = None
        self.tracker: Tracker | None = None
        self.intrinsics: dict[str, Any] = {"source": cfg.intrinsics_source}
        if cfg.camera_info_topic:
            self._camera_info_name = self.resolve_topic_name(cfg.camera_info_topic)
            self.intrinsics.update({"topic": self._camera_info_name, "received": 0, "camera_name": None})
        else:
            camera_path = required_file(cfg.camera_file, "camera_synthetic.yaml", "camera_file")
            self.intrinsics.update({"file": str(camera_path)})
            self._use_camera(load_camera(camera_path))

        self._cb_io = ReentrantCallbackGroup()
        self._cb_timer = MutuallyExclusiveCallbackGroup()
        self._pose_pubs = {
            rid: self.create_publisher(
                PoseStamped, names.relative(names.pose_topic(rid)), profile(names.POSE_QOS)
            )
            for rid in self.robot_ids
        }
        self._status_pub = self.create_publisher(
            String, names.relative(names.TRACKER_STATUS_TOPIC), profile(names.STATUS_QOS)
        )
        self._diag_pub = self.create_publisher(
            DiagnosticArray, names.DIAGNOSTICS_TOPIC, profile(names.DIAGNOSTICS_QOS)
        )
        self._obstacles = ObstacleTracker(self.layout.robots, self.layout.settings.obstacles)
        self._obstacle_pub = None
        if self.layout.robots.obstacles:
            from visualization_msgs.msg import MarkerArray

            self._obstacle_pub = self.create_publisher(
                MarkerArray, names.relative(names.OBSTACLES_TOPIC), profile(names.OBSTACLES_QOS)
            )
        self._image_pub = (
            self.create_publisher(Image, names.relative(names.TRACKER_IMAGE_TOPIC), profile(names.IMAGE_QOS))
            if cfg.publish_image
            else None
        )
        if cfg.camera_info_topic:
            self._camera_info_sub = self.create_subscription(
                CameraInfo,
                cfg.camera_info_topic,
                self._on_camera_info,
                profile(names.subscription_qos(names.IMAGE_QOS)),  # best effort: matches any driver
                callback_group=self._cb_io,
            )

        self.source: FrameSource = self._make_source(kind)
        self.hardware_id = self._hardware_id(kind)
        self._rate = RateMeter()
        self._latency = RollingStats()
        self._processing = RollingStats()
        self._last_status_s = time.monotonic()
        self._last_frame_s: float | None = None
        self._last_image_s = -math.inf
        self._floor_errors: tuple[Any, int] | None = None  # (PoseErrors, frame count when measured)
        self._frames = 0
        self._status_lock = threading.Lock()
        self._last_status: dict[str, Any] = {}
        self._stop = threading.Event()
        self._heartbeat = self.create_timer(cfg.heartbeat_period_s / 2.0, self._on_heartbeat, self._cb_timer)
        self._diag_timer = self.create_timer(cfg.diagnostics_period_s, self._on_diagnostics, self._cb_timer)
        self._worker = threading.Thread(target=self._run, name="overhead_tracker_detection", daemon=True)
        self._worker.start()
        cam = self.inputs.camera if self.inputs is not None else None
        self.get_logger().info(
            f"tracking {list(self.robot_ids)} from source={cfg.source} ({self.hardware_id}); intrinsics: "
            + (
                f"{cfg.intrinsics_source} {self.intrinsics.get('file')} "
                f"({cam.name} {cam.width_px}x{cam.height_px})"
                if cam is not None
                else f"sensor_msgs/CameraInfo on {self.intrinsics.get('topic')} (waiting)"
            )
            + f"; camera pose: {self._calibration_path or 'solved from the floor markers'}"
        )

    def _use_camera(self, camera: CameraModel) -> None:
        """Build the inputs and the tracker for ``camera`` (the camera pose file is checked against it)."""
        inp = with_camera(self.layout, camera, self._calibration_path)
        s = inp.settings
        self.tracker = Tracker(
            inp.camera, inp.arena, inp.robots, inp.camera_pose, None, s.detector, s.calibration, s.tracker
        )
        self.inputs = inp
        self._set_intrinsics(
            camera_name=camera.name, image_size=[camera.width_px, camera.height_px], error=None
        )

    def _set_intrinsics(self, **values: Any) -> None:
        """Update the intrinsics' status fields (``None`` removes one)."""
        with self._intr_lock:
            for k, v in values.items():
                if v is None:
                    self.intrinsics.pop(k, None)
                else:
                    self.intrinsics[k] = v

    def _intrinsics_status(self) -> dict[str, Any]:
        with self._intr_lock:
            return dict(self.intrinsics)

    def _hardware_id(self, kind: SourceKind) -> str:
        cfg = self.config
        if kind is SourceKind.DEVICE:
            return f"/dev/video{cfg.device}" if cfg.device.isdigit() else cfg.device
        if kind is SourceKind.VIDEO:
            return cfg.video_path
        if kind is SourceKind.FOLDER:
            return cfg.image_glob
        if kind is SourceKind.TOPIC:
            return self.resolve_topic_name(cfg.image_topic)
        assert self.inputs is not None
        return f"synthetic:{self.inputs.camera.name}"

    # -- setup ----------------------------------------------------------------------------------------

    def _read_parameters(self) -> LiveConfig:
        """The parameters as a validated :class:`LiveConfig`.

        Scalars are declared with dynamic typing and converted here, so ``-p device:=0`` (an integer on
        the command line) and ``-p rate_hz:=10`` work; anything else of the wrong type is a
        :class:`ConfigError` naming the parameter.
        """
        from rclpy.exceptions import ParameterException

        values: dict[str, Any] = {}
        defaults = LiveConfig()
        for f in dataclasses.fields(LiveConfig):
            tp = LiveConfig.parameter_types()[f.name]
            ro = f.name not in LIVE_PARAMETERS
            doc = f.metadata.get("description", "") + (
                " (read-only: set at start-up)" if ro else " (live: may be set while the node runs)"
            )
            if tp is tuple:
                try:
                    p = self.declare_parameter(
                        f.name,
                        Parameter.Type.STRING_ARRAY,
                        ParameterDescriptor(description=doc, read_only=ro),
                    )
                except ParameterException as ex:
                    raise ConfigError(f"parameter {f.name} must be a list of strings ({ex})") from None
                values[f.name] = tuple(str(x) for x in (p.value or ()))
                continue
            desc = ParameterDescriptor(description=doc, dynamic_typing=True, read_only=ro)
            values[f.name] = _parameter_value(
                f.name, tp, self.declare_parameter(f.name, getattr(defaults, f.name), desc).value
            )
        cfg = LiveConfig(**values)
        cfg.validate()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        return cfg

    def _proposed_config(self, parameters: list[Parameter]) -> LiveConfig:
        """The configuration a set of (live) parameters gives; raises ConfigError naming the value."""
        types = LiveConfig.parameter_types()
        changes = {
            p.name: _parameter_value(p.name, types[p.name], p.value) for p in parameters if p.name in types
        }
        cfg = dataclasses.replace(self.config, **changes)
        cfg.validate()
        return cfg

    def _on_set_parameters(self, parameters: list[Parameter]) -> Any:
        """Live parameters (:data:`LIVE_PARAMETERS`) are validated here and take effect at once (the
        detection thread and the timers read ``self.config`` anew); read-only ones are refused by rclpy."""
        from rcl_interfaces.msg import SetParametersResult

        try:
            cfg = self._proposed_config(parameters)
        except ConfigError as ex:
            return SetParametersResult(successful=False, reason=str(ex))
        self.config = cfg  # one reference swap: every reader sees the old or the new configuration
        return SetParametersResult(successful=True)

    def _clock_ns(self) -> int:
        return int(self.get_clock().now().nanoseconds)

    def _make_source(self, kind: SourceKind) -> FrameSource:
        cfg = self.config
        poll = cfg.source_poll_s
        if kind is SourceKind.FOLDER:
            folder = ImageFolderSource(
                cfg.image_glob, cfg.rate_hz, cfg.loop, self._clock_ns, cfg.capture_latency_s
            )
            return FrameGrabber(folder, poll) if cfg.rate_hz > 0 else folder
        if kind in (SourceKind.DEVICE, SourceKind.VIDEO):
            target: int | str = cfg.video_path if kind is SourceKind.VIDEO else cfg.device
            if isinstance(target, str) and target.isdigit():
                target = int(target)
            reconnect = ReconnectSettings(
                cfg.reconnect_initial_s, 2.0, max(cfg.reconnect_max_s, cfg.reconnect_initial_s)
            )
            timing = CaptureTiming(cfg.use_driver_timestamps, cfg.capture_latency_s)
            # a device runs at its own rate (pacing its reads would let its driver queue old frames)
            rate = cfg.rate_hz if kind is SourceKind.VIDEO else 0.0
            cap = VideoCaptureSource(target, rate, cfg.loop, reconnect, self._clock_ns, timing=timing)
            return FrameGrabber(cap, poll) if kind is SourceKind.DEVICE or rate > 0 else cap
        if kind is SourceKind.TOPIC:
            slot = LatestFrameSlot()
            self._slot = slot
            self._image_sub = self.create_subscription(
                Image,
                cfg.image_topic,
                self._on_image,
                profile(names.subscription_qos(names.IMAGE_QOS)),
                callback_group=self._cb_io,
            )
            return slot
        # Synthetic camera: render the simulator's ground truth through the same camera model.
        inp = self.inputs
        assert inp is not None
        true_pose_file = required_file(
            cfg.synthetic_camera_pose_file, "calibration_synthetic.yaml", "synthetic_camera_pose_file"
        )
        true_pose = load_camera_pose(true_pose_file, inp.camera)
        renderer = SceneRenderer(
            inp.camera, true_pose, inp.arena, inp.robots, inp.settings.render, cfg.synthetic_seed
        )
        effects = ImageEffects(
            exposure_s=cfg.synthetic_exposure_s,
            motion_blur_px=cfg.synthetic_blur_px,
            noise_sigma_dn=cfg.synthetic_noise_dn,
            gradient_x=cfg.synthetic_gradient_x,
            gradient_y=cfg.synthetic_gradient_y,
            gain_jitter=cfg.synthetic_gain_jitter,
            offset_jitter_dn=cfg.synthetic_offset_jitter_dn,
        )
        cam = SyntheticCamera(
            renderer, effects, cfg.rate_hz, cfg.ground_truth_timeout_s, cfg.synthetic_settle_s
        )
        self._synthetic = cam
        self._truth_subs = [
            self.create_subscription(
                PoseStamped,
                names.relative(names.ground_truth_topic(rid)),
                functools.partial(self._on_truth, rid),
                profile(names.subscription_qos(names.GROUND_TRUTH_QOS)),
                callback_group=self._cb_io,
            )
            for rid in self.robot_ids
        ]
        return cam

    # -- callbacks (never wait for detection) ---------------------------------------------------------

    def _on_truth(self, robot_id: str, msg: PoseStamped) -> None:
        q = msg.pose.orientation
        stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        self._synthetic.update_truth(
            robot_id,
            stamp,
            float(msg.pose.position.x),
            float(msg.pose.position.y),
            yaw_from_quaternion(q.x, q.y, q.z, q.w),
        )

    def _on_image(self, msg: Image) -> None:
        stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        src = StampSource.HEADER
        if stamp == 0:
            stamp, src = self._clock_ns(), StampSource.READ_TIME
        name = f"{msg.header.frame_id}@{stamp}"
        try:
            img = image_from_fields(msg.encoding, msg.height, msg.width, msg.step, msg.data)
            self._slot.put(Frame(img, stamp, name, stamp_source=src))
        except ImageError as ex:
            self._slot.put(Frame(None, stamp, name, str(ex), stamp_source=src))

    def _on_camera_info(self, msg: CameraInfo) -> None:
        """Convert the intrinsics; the detection thread takes them up before its next frame."""
        roi = msg.roi
        try:
            cam: CameraModel | str = camera_from_camera_info(
                int(msg.width),
                int(msg.height),
                str(msg.distortion_model),
                list(msg.d),
                list(msg.k),
                name=str(msg.header.frame_id) or "camera_info",
                where=f"camera_info on {self._camera_info_name}",
                binning=(int(msg.binning_x), int(msg.binning_y)),
                roi=(int(roi.x_offset), int(roi.y_offset), int(roi.height), int(roi.width)),
            )
        except TrackerError as ex:
            cam = str(ex)
        with self._intr_lock:
            self._camera_info_count += 1
            self._pending_camera = cam

    def _take_camera_info(self) -> None:
        """In the detection thread: use a new CameraInfo (rebuilding the tracker if it changed)."""
        with self._intr_lock:
            pending, self._pending_camera = self._pending_camera, None
            self.intrinsics["received"] = self._camera_info_count
            old_error = self.intrinsics.get("error")
        if pending is None:
            return
        if isinstance(pending, str):
            if old_error != pending:
                self.get_logger().error(pending)
            self._set_intrinsics(error=pending)
            self.tracker, self.inputs = None, None
            return
        if self.inputs is not None and self.inputs.camera == pending:
            return
        try:
            self._use_camera(pending)
        except TrackerError as ex:  # e.g. the camera pose file is for another image size
            msg = f"{self.intrinsics.get('topic')}: {ex}"
            if old_error != msg:
                self.get_logger().error(msg)
            self._set_intrinsics(error=msg)
            self.tracker, self.inputs = None, None
            return
        self.get_logger().info(
            f"intrinsics from {self.intrinsics.get('topic')}: {pending.name} {pending.width_px}x"
            f"{pending.height_px}, fx {pending.matrix[0]:.2f} fy {pending.matrix[4]:.2f} px"
        )

    def _on_heartbeat(self) -> None:
        now = time.monotonic()
        with self._status_lock:
            if now - self._last_status_s < self.config.heartbeat_period_s:
                return
            since = None if self._last_frame_s is None else now - self._last_frame_s
            status = heartbeat_status(
                self.robot_ids,
                camera_state=self.source.state,
                source=self.source.info(),
                frame_rate_hz=self._rate.rate_hz(now),
                seconds_since_frame=since,
                intrinsics=self._intrinsics_status(),
            )
            if self._last_frame_s is None:
                self._last_status = status
            self._publish_status(status)

    def _on_diagnostics(self) -> None:
        now = time.monotonic()
        with self._status_lock:
            status = dict(self._last_status)
            since = None if self._last_frame_s is None else now - self._last_frame_s
        if not status:
            status = heartbeat_status(
                self.robot_ids,
                camera_state=self.source.state,
                source=self.source.info(),
                frame_rate_hz=0.0,
                seconds_since_frame=None,
                intrinsics=self._intrinsics_status(),
            )
        # the camera's state and counters now, the tracking figures of the last frame
        status["camera_state"] = self.source.state.value
        status["source"] = self.source.info()
        status["intrinsics"] = self._intrinsics_status()
        status["frame_rate_hz"] = round(self._rate.rate_hz(now), 2)
        report = tracker_report(
            status,
            self.robot_ids,
            name=self.get_fully_qualified_name(),
            hardware_id=self.hardware_id,
            seconds_since_frame=since,
            stale_after_s=self.config.stale_after_s,
            max_latency_ms=self.config.max_latency_ms,
        )
        self._diag_pub.publish(diagnostics_to_msg([report], self._clock_ns()))

    # -- detection thread -----------------------------------------------------------------------------

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                frame = self.source.read(self.config.source_poll_s)
            except TrackerError as ex:
                self.get_logger().error(f"camera source: {ex}", throttle_duration_sec=5.0)
                time.sleep(self.config.source_poll_s)
                continue
            if frame is None or self._stop.is_set():
                continue
            try:
                self._handle(frame)
            except Exception as ex:  # keep the thread alive; report every unexpected failure
                self.get_logger().error(
                    f"frame {frame.name}: {type(ex).__name__}: {ex}", throttle_duration_sec=5.0
                )

    def _handle(self, frame: Frame) -> None:
        if self.config.camera_info_topic:
            self._take_camera_info()
        error = frame.error
        result = None
        missing_reason = "frame_error"
        tracker = self.tracker
        if tracker is None:
            missing_reason = "no_intrinsics"
            intr = self._intrinsics_status()
            error = intr.get("error") or (
                f"no intrinsics yet: waiting for sensor_msgs/CameraInfo on {intr.get('topic')}"
            )
        elif frame.image is not None:
            try:
                result = tracker.process(frame.image)
            except TrackerError as ex:  # wrong size or format
                error = str(ex)
                self.get_logger().error(f"frame {frame.name}: {ex}", throttle_duration_sec=5.0)
        self._frames += 1
        earlier = None
        if result is not None and result.floor_errors is not None:
            self._floor_errors = (result.floor_errors, self._frames)
        elif self._floor_errors is not None:
            earlier = (self._floor_errors[0], self._frames - self._floor_errors[1])
        if result is not None:
            header_stamp = _stamp(frame.stamp_ns)
            for rid, p in result.poses.items():
                msg = PoseStamped()
                msg.header.stamp = header_stamp
                msg.header.frame_id = names.WORLD_FRAME
                msg.pose.position.x = p.x_m
                msg.pose.position.y = p.y_m
                msg.pose.position.z = 0.0
                msg.pose.orientation.z = math.sin(0.5 * p.theta_rad)
                msg.pose.orientation.w = math.cos(0.5 * p.theta_rad)
                self._pose_pubs[rid].publish(msg)
            if self._obstacle_pub is not None and result.obstacles:
                seen = {k: (p.x_m, p.y_m) for k, p in result.obstacles.items()}
                tracked = self._obstacles.update(frame.stamp_ns, seen)
                ups = obstacle_updates(tracked, self.layout.settings.obstacles.lifetime_s)
                self._obstacle_pub.publish(obstacles_to_msg(ups))
            self._processing.add(1000.0 * result.processing_s)
        now = time.monotonic()
        self._rate.tick(now)
        self._latency.add((self._clock_ns() - frame.stamp_ns) / 1e6)
        with self._status_lock:
            self._last_frame_s = now
            status = frame_status(
                result,
                self.robot_ids,
                stamp_ns=frame.stamp_ns,
                frame=frame.name,
                camera_state=self.source.state,
                source=self.source.info(),
                frame_rate_hz=self._rate.rate_hz(now),
                latency_ms=self._latency.summary(),
                processing_ms=self._processing.summary(),
                error=error,
                earlier_floor_errors=earlier,
                intrinsics=self._intrinsics_status(),
                stamp_source=frame.stamp_source.value,
                missing_reason=missing_reason,
            )
            self._last_status = status
            self._publish_status(status)
        if (
            self._image_pub is not None
            and result is not None
            and frame.image is not None
            and now - self._last_image_s >= 1.0 / max(self.config.image_rate_hz, 1e-6)
        ):
            self._last_image_s = now
            self._publish_image(frame, result)

    def _publish_status(self, status: dict[str, Any]) -> None:
        self._last_status_s = time.monotonic()
        self._status_pub.publish(String(data=json.dumps(status)))

    def _publish_image(self, frame: Frame, result: Any) -> None:
        assert frame.image is not None and self._image_pub is not None and self.inputs is not None
        annotated = draw_tracking(frame.image, self.inputs.camera, result, self._heights, self._sizes)
        enc, h, w, step, data = image_to_fields(annotated)
        msg = Image(encoding=enc, height=h, width=w, step=step, data=data, is_bigendian=0)
        msg.header.stamp = _stamp(frame.stamp_ns)
        msg.header.frame_id = self.inputs.camera.name
        self._image_pub.publish(msg)

    # -- shutdown -------------------------------------------------------------------------------------

    def destroy_node(self) -> None:
        """Stop the detection thread, close the source, then destroy the node."""
        self._stop.set()
        if self._worker.is_alive():
            self._worker.join(timeout=5.0)
        self.source.close()
        super().destroy_node()
