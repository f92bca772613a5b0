"""Parameters of the live tracker node, as a frozen dataclass (pure: no ROS import).

Every field is a ROS parameter of the node with the same name (``--ros-args -p source:=folder`` or a
``--params-file``); the node declares them from this class, so names, types, defaults and
descriptions live here only.

No silent defaults for a real camera: ``source`` must be given; the shipped synthetic camera
(``camera_synthetic.yaml``) is used only with ``source:=synthetic``. Every real source (``device``,
``video``, ``folder``, ``topic``) needs the camera's intrinsics, ``camera_file`` (a ROS camera
calibration YAML, e.g. from ``overhead-calibrate-intrinsics``) or ``camera_info_topic``
(``sensor_msgs/CameraInfo``, as ROS camera drivers publish), and the camera pose: ``calibration_file``
(``CAL.yaml`` from ``overhead-calibrate``) or an ``arena_file`` with the arena's measured floor
markers (the shipped ``arena.yaml`` describes the synthetic arena; it is taken for the dictionary and
floor ids only with a ``calibration_file``). :meth:`LiveConfig.validate` names the missing parameter.

Entry points
------------
:class:`LiveConfig`
    The parameters, with :meth:`LiveConfig.validate`.
:class:`SourceKind`
    Values of the ``source`` parameter.
:func:`default_config_dir`, :func:`resolve_file`, :func:`required_file`
    Where the shipped configuration lives.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

from .exceptions import ConfigError


class SourceKind(Enum):
    """Where frames come from (parameter ``source``)."""

    SYNTHETIC = "synthetic"  # render the simulator's /<id>/ground_truth poses
    DEVICE = "device"  # cv2.VideoCapture on a V4L2 device (parameter ``device``)
    VIDEO = "video"  # cv2.VideoCapture on a video file (``video_path``)
    FOLDER = "folder"  # image files (``image_glob``) played at ``rate_hz``
    TOPIC = "topic"  # sensor_msgs/Image on ``image_topic`` (bgr8, rgb8, mono8)


def _d(text: str) -> dict[str, str]:
    return {"description": text}


@dataclass(frozen=True)
class LiveConfig:
    """ROS parameters of ``overhead-tracker`` (live mode). Units are in the names and descriptions."""

    source: str = field(
        default="",
        metadata=_d("frame source (required): synthetic, device, video, folder, topic"),
    )
    device: str = field(default="0", metadata=_d("V4L2 device index or path (source=device)"))
    video_path: str = field(default="", metadata=_d("video file (source=video)"))
    image_glob: str = field(default="", metadata=_d("image files, glob pattern or directory (source=folder)"))
    image_topic: str = field(
        default="camera/image_raw", metadata=_d("sensor_msgs/Image topic (source=topic)")
    )
    rate_hz: float = field(
        default=30.0,
        metadata=_d(
            "frame rate of folder/video playback and of the synthetic camera, Hz (0: every frame, as fast "
            "as processed); a device runs at its own rate"
        ),
    )
    loop: bool = field(default=False, metadata=_d("restart a folder or video file at its end"))
    camera_file: str = field(
        default="",
        metadata=_d(
            "ROS camera calibration YAML (intrinsics); required by every real source unless "
            "camera_info_topic is set; empty with source=synthetic: camera_synthetic.yaml"
        ),
    )
    camera_info_topic: str = field(
        default="",
        metadata=_d(
            "sensor_msgs/CameraInfo topic giving the intrinsics instead of camera_file (real sources)"
        ),
    )
    arena_file: str = field(
        default="",
        metadata=_d(
            "arena.yaml (dictionary, floor markers); required by a real source without calibration_file; "
            "empty: the shipped config/tracker/arena.yaml"
        ),
    )
    robots_file: str = field(
        default="", metadata=_d("robots.yaml (empty: the shipped config/tracker/robots.yaml)")
    )
    calibration_file: str = field(
        default="",
        metadata=_d("CAL.yaml camera pose (empty: solve it from the floor markers, keep the last good)"),
    )
    settings_file: str = field(
        default="", metadata=_d("optional tracker settings YAML (detector, tracker, ...)")
    )
    robots: tuple[str, ...] = field(default=(), metadata=_d("robot ids to track (empty: all of robots.yaml)"))
    publish_image: bool = field(default=False, metadata=_d("publish an annotated image on tracker/image"))
    image_rate_hz: float = field(default=2.0, metadata=_d("largest rate of the annotated image, Hz"))
    source_poll_s: float = field(
        default=0.1,
        metadata=_d("longest wait of the detection thread for a frame before it checks for shutdown, s"),
    )
    heartbeat_period_s: float = field(default=1.0, metadata=_d("status period while no frame arrives, s"))
    reconnect_initial_s: float = field(default=0.5, metadata=_d("first reopen delay of a failed camera, s"))
    reconnect_max_s: float = field(default=8.0, metadata=_d("longest reopen delay of a failed camera, s"))
    use_driver_timestamps: bool = field(
        default=True,
        metadata=_d("device: stamp frames with the V4L2 buffer timestamp (CAP_PROP_POS_MSEC) when usable"),
    )
    capture_latency_s: float = field(
        default=0.0,
        metadata=_d(
            "device/video/folder: time from exposure to the frame being read, subtracted from the read "
            "time when there is no usable driver timestamp, s (measure it: film a clock)"
        ),
    )
    diagnostics_period_s: float = field(default=1.0, metadata=_d("period of /diagnostics, s"))
    stale_after_s: float = field(
        default=2.0, metadata=_d("no frame processed for this long: diagnostics level STALE, s")
    )
    max_latency_ms: float = field(
        default=250.0, metadata=_d("frame-to-publish latency (p95) above this: diagnostics level WARN, ms")
    )
    synthetic_camera_pose_file: str = field(
        default="",
        metadata=_d("true camera pose of the synthetic camera (empty: calibration_synthetic.yaml)"),
    )
    synthetic_exposure_s: float = field(
        default=0.01, metadata=_d("synthetic exposure (motion blur of moving robots), s")
    )
    synthetic_blur_px: float = field(
        default=0.0, metadata=_d("synthetic global linear blur (camera shake), px")
    )
    synthetic_noise_dn: float = field(default=2.0, metadata=_d("synthetic Gaussian sensor noise, DN of 255"))
    synthetic_gain_jitter: float = field(
        default=0.05, metadata=_d("synthetic per-frame relative gain change")
    )
    synthetic_offset_jitter_dn: float = field(
        default=5.0, metadata=_d("synthetic per-frame brightness change, DN")
    )
    synthetic_gradient_x: float = field(
        default=0.15, metadata=_d("synthetic lighting gradient, left to right")
    )
    synthetic_gradient_y: float = field(
        default=-0.1, metadata=_d("synthetic lighting gradient, top to bottom")
    )
    synthetic_seed: int = field(
        default=0, metadata=_d("seed of the synthetic floor texture, noise and jitter")
    )
    synthetic_settle_s: float = field(
        default=0.003,
        metadata=_d("synthetic: wait after a new ground-truth pose for the other robots' of that step, s"),
    )
    ground_truth_timeout_s: float = field(
        default=0.5,
        metadata=_d("synthetic: robots whose ground truth is older than the newest by this are not drawn, s"),
    )

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the parameter (and the value) for anything bad or missing."""
        kinds = [k.value for k in SourceKind]
        if not self.source:
            raise ConfigError(
                f"parameter source is not set; use one of {kinds} (synthetic renders the simulator's "
                "ground truth; the others read a real camera and need its camera_file)"
            )
        if self.source not in kinds:
            raise ConfigError(f"parameter source must be one of {kinds}, got {self.source!r}")
        for name in (
            "rate_hz",
            "image_rate_hz",
            "synthetic_exposure_s",
            "synthetic_blur_px",
            "synthetic_noise_dn",
            "synthetic_offset_jitter_dn",
            "synthetic_settle_s",
            "capture_latency_s",
        ):
            v = getattr(self, name)
            if not v >= 0:
                raise ConfigError(f"parameter {name} must be >= 0, got {v!r}")
        for name in (
            "source_poll_s",
            "heartbeat_period_s",
            "reconnect_initial_s",
            "reconnect_max_s",
            "ground_truth_timeout_s",
            "diagnostics_period_s",
            "stale_after_s",
            "max_latency_ms",
        ):
            v = getattr(self, name)
            if not v > 0:
                raise ConfigError(f"parameter {name} must be > 0, got {v!r}")
        if not 0 <= self.synthetic_gain_jitter < 1:
            raise ConfigError(
                f"parameter synthetic_gain_jitter must be in [0, 1), got {self.synthetic_gain_jitter!r}"
            )
        if self.kind is SourceKind.SYNTHETIC and not self.rate_hz > 0:
            raise ConfigError(f"parameter rate_hz must be > 0 for the synthetic camera, got {self.rate_hz!r}")
        needs = {
            SourceKind.VIDEO: "video_path",
            SourceKind.FOLDER: "image_glob",
            SourceKind.TOPIC: "image_topic",
        }
        req = needs.get(self.kind)
        if req and not getattr(self, req):
            raise ConfigError(f"parameter {req} must be set for source={self.source}")
        self._check_real_camera_inputs()

    def _check_real_camera_inputs(self) -> None:
        src = f"source={self.source}"
        if self.kind is SourceKind.SYNTHETIC:
            if self.camera_info_topic:
                raise ConfigError(
                    "parameter camera_info_topic is for real sources; the synthetic camera renders "
                    "through camera_file"
                )
            return
        if not self.camera_file and not self.camera_info_topic:
            raise ConfigError(
                f"parameter camera_file must be set for {src}: the camera's intrinsics, a ROS camera "
                "calibration YAML (overhead-calibrate-intrinsics writes one); or set camera_info_topic to "
                "take them from a sensor_msgs/CameraInfo topic. The synthetic camera's file is used only "
                "with source=synthetic"
            )
        if self.camera_file and self.camera_info_topic:
            raise ConfigError(
                f"parameters camera_file ({self.camera_file!r}) and camera_info_topic "
                f"({self.camera_info_topic!r}) are both set; give the intrinsics one way"
            )
        if not self.calibration_file and not self.arena_file:
            raise ConfigError(
                f"parameter arena_file must be set for {src} without a calibration_file: the camera pose "
                "is solved from the arena's measured floor markers (the shipped arena.yaml describes the "
                "synthetic arena); or set calibration_file (CAL.yaml written by overhead-calibrate)"
            )

    @property
    def intrinsics_source(self) -> str:
        """Where the intrinsics come from: ``synthetic``, ``file`` or ``camera_info``."""
        if self.kind is SourceKind.SYNTHETIC:
            return "synthetic"
        return "camera_info" if self.camera_info_topic else "file"

    @property
    def kind(self) -> SourceKind:
        return SourceKind(self.source)

    @staticmethod
    def parameter_types() -> dict[str, type]:
        """Field name -> Python type (``str``, ``float``, ``int``, ``bool``, ``tuple`` for string arrays)."""
        hints = typing.get_type_hints(LiveConfig)
        out: dict[str, type] = {}
        for f in dataclasses.fields(LiveConfig):
            tp = hints[f.name]
            out[f.name] = tuple if typing.get_origin(tp) is tuple else tp
        return out


def default_config_dir() -> Path:
    """``config/tracker`` of the source tree this package is installed from (editable install)."""
    return Path(__file__).resolve().parents[2] / "config" / "tracker"


def required_file(value: str, default_name: str, parameter: str) -> Path:
    """Like :func:`resolve_file` for a parameter that always names a file (its default is shipped)."""
    p = resolve_file(value, default_name, parameter)
    assert p is not None  # a default name always resolves or raises
    return p


def resolve_file(value: str, default_name: str | None, parameter: str) -> Path | None:
    """The file a parameter names, or the shipped default when it is empty (None if no default).

    Raises
    ------
    ConfigError
        If the named (or default) file does not exist.
    """
    if value:
        p = Path(value).expanduser()
        if p.is_dir():
            raise ConfigError(f"parameter {parameter}: {value!r} is a directory, not a file")
        if not p.is_file():
            raise ConfigError(f"parameter {parameter}: file {value!r} does not exist")
        return p
    if default_name is None:
        return None
    p = default_config_dir() / default_name
    if not p.is_file():
        raise ConfigError(f"parameter {parameter} is empty and the default {p} does not exist; set it")
    return p
