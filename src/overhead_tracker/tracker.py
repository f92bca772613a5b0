"""The tracker: one frame in, every robot's floor pose (or the reason it is missing) out (pure: no ROS).

Algorithm
---------
1. Detect ArUco markers (:class:`~overhead_tracker.detection.MarkerDetector`), either in the whole
   frame or, while robots are tracked, in small windows around their predicted markers (the last
   corners moved by the last image velocity). The whole frame is searched when a robot was lost (at
   most every ``lost_search_period_frames`` frames, at once in the same frame when a tracked robot
   leaves its window), every ``full_search_period_frames`` frames, and whenever floor markers are
   needed to solve the camera pose.
2. Camera pose: fixed (from ``CAL.yaml``), or solved from the floor markers
   (:func:`~overhead_tracker.calibration.solve_camera_pose`) on each frame, or on each whole-frame
   search keeping the last good one (:class:`CameraPosePolicy`). With a fixed pose the floor markers
   seen in whole-frame searches are still reprojected, to monitor the camera (``floor_errors``).
3. Robot pose: the undistorted viewing rays of the marker's four corners are intersected with the
   horizontal plane at the marker's height; a square of the marker's size is fitted to the four
   points (:func:`~overhead_tracker.geometry.fit_square`): its centre is the position and its x axis
   (left edge to right edge) the heading. A marker id seen twice is not guessed between
   (``DUPLICATE_MARKER``); a marker whose fitted size is off by more than ``max_marker_size_error``
   is rejected (``SIZE_MISMATCH``).

Entry points
------------
:class:`Tracker`
    ``process(image) -> FrameResult``.
:func:`locate_marker`
    Floor pose of one marker from its corners, the camera and the marker's size and height.
:class:`FrameResult`, :class:`RobotPose`, :class:`MissingReason`, :class:`SearchMode`,
:class:`CameraPosePolicy`, :class:`PoseSource`
    What a frame gives.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from dataclasses import dataclass, field, replace
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from .calibration import PoseErrors, evaluate_pose, floor_observations, solve_camera_pose
from .camera import CameraModel, CameraPose, intersect_rays_with_plane
from .config import ArenaConfig, RobotMarker, RobotsConfig, check_layout
from .detection import MarkerDetection, MarkerDetector, Window, to_gray
from .exceptions import CalibrationError, GeometryError
from .geometry import SquareFit, fit_square
from .settings import CalibrationSettings, DetectorSettings, TrackerSettings


class MissingReason(Enum):
    """Why a robot has no pose in a frame."""

    NOT_SEEN = "not_seen"
    DUPLICATE_MARKER = "duplicate_marker_id"
    SIZE_MISMATCH = "marker_size_mismatch"
    BAD_GEOMETRY = "ray_misses_marker_plane"
    NO_CAMERA_POSE = "no_camera_pose"
    FRAME_ERROR = "frame_error"


class SearchMode(Enum):
    """Where markers were searched for in a frame."""

    FULL = "full"
    WINDOWS = "windows"


class CameraPosePolicy(Enum):
    """Where the camera pose comes from."""

    #: Given once (``CAL.yaml``); floor markers are only used to monitor the reprojection error.
    FIXED = "fixed"
    #: Solved from the floor markers of every frame; a frame without enough of them has no poses.
    EACH_FRAME = "each_frame"
    #: Solved on every whole-frame search; the last good pose is kept in between and on failures.
    KEEP_LAST = "keep_last"


class PoseSource(Enum):
    """Where this frame's camera pose came from."""

    FIXED = "fixed"
    THIS_FRAME = "this_frame"
    PREVIOUS = "previous"
    NONE = "none"


@dataclass(frozen=True, eq=False)
class RobotPose:
    """One robot's pose on the floor.

    Attributes
    ----------
    robot_id : str
    x_m, y_m : float
        Marker centre projected on the floor, world frame, m.
    theta_rad : float
        Heading (the marker's x axis) in ``(-pi, pi]``, rad.
    marker_id : int
    corners_px : ndarray, shape (4, 2), px
        Detected corners (distorted image).
    size_ratio : float
        Fitted marker size over configured size.
    residual_m : float
        RMS corner residual of the square fit on the marker's plane, m.
    """

    robot_id: str
    x_m: float
    y_m: float
    theta_rad: float
    marker_id: int
    corners_px: NDArray[np.float64]
    size_ratio: float
    residual_m: float

    def as_list(self) -> list[float]:
        """``[x_m, y_m, theta_rad]``."""
        return [self.x_m, self.y_m, self.theta_rad]


@dataclass(frozen=True, eq=False)
class FrameResult:
    """Everything one frame gave.

    Attributes
    ----------
    poses : dict robot id -> RobotPose
        Robots found in this frame only (never a stale pose).
    missing : dict robot id -> MissingReason
        Every other robot of the layout.
    search : SearchMode
    pose_source : PoseSource
    camera_pose : CameraPose or None
    floor_errors : PoseErrors or None
        Reprojection of the camera pose over the floor markers of this frame (whole-frame searches).
    floor_markers_seen : tuple of int
    calibration_message : str or None
        Why the camera pose could not be solved in this frame, if it was tried and failed.
    unknown_ids : tuple of int
        Detected marker ids that belong to neither the floor nor a robot.
    detections : list of MarkerDetection
    processing_s : float
        Wall time spent in :meth:`Tracker.process`, s.
    obstacles : dict marker name -> RobotPose
        The ``obstacle`` markers (people, foreign robots) found in this frame; one that is not seen is
        simply absent (it is not a robot of ours: nothing is missing).
    """

    poses: dict[str, RobotPose]
    missing: dict[str, MissingReason]
    search: SearchMode
    pose_source: PoseSource
    camera_pose: CameraPose | None
    floor_errors: PoseErrors | None = None
    floor_markers_seen: tuple[int, ...] = ()
    calibration_message: str | None = None
    unknown_ids: tuple[int, ...] = ()
    detections: list[MarkerDetection] = field(default_factory=list)
    processing_s: float = 0.0
    obstacles: dict[str, RobotPose] = field(default_factory=dict)


def locate_marker(
    camera: CameraModel,
    pose: CameraPose,
    corners_px: NDArray[np.float64],
    size_m: float,
    height_m: float,
    detector: DetectorSettings | None = None,
) -> SquareFit:
    """Floor pose of a marker lying flat at ``height_m`` from its four detected corners.

    Parameters
    ----------
    camera : CameraModel
    pose : CameraPose
    corners_px : ndarray, shape (4, 2), px
        ArUco order, distorted image.
    size_m, height_m : float
        Marker side and height of its face above the floor, m.
    detector : DetectorSettings
        Undistortion iterations.

    Returns
    -------
    SquareFit
        ``center`` (x, y) m, ``theta_rad``, ``scale``, ``residual_m``.

    Raises
    ------
    GeometryError
        If a corner's ray does not meet the plane in front of the camera.
    """
    detector = detector or DetectorSettings()
    n = camera.undistort(corners_px, detector.undistort_max_iterations, detector.undistort_eps_px)
    pts = intersect_rays_with_plane(pose, n, height_m)
    return fit_square(pts[:, :2], size_m)


@dataclass
class _Track:
    corners_px: NDArray[np.float64]
    velocity_px: NDArray[np.float64]
    frame: int


class Tracker:
    """Frame-by-frame robot tracker for one camera.

    Parameters
    ----------
    camera : CameraModel
    arena : ArenaConfig
    robots : RobotsConfig
    camera_pose : CameraPose or None
        The camera pose over the floor, or None to solve it from the floor markers.
    policy : CameraPosePolicy or None
        Defaults to FIXED with a pose and KEEP_LAST without.
    detector, calibration, tracker : settings
        See :mod:`overhead_tracker.settings`.

    Notes
    -----
    Keeps state between frames (windows, camera pose); not thread-safe.
    """

    def __init__(
        self,
        camera: CameraModel,
        arena: ArenaConfig,
        robots: RobotsConfig,
        camera_pose: CameraPose | None = None,
        policy: CameraPosePolicy | None = None,
        detector: DetectorSettings | None = None,
        calibration: CalibrationSettings | None = None,
        tracker: TrackerSettings | None = None,
    ) -> None:
        detector = detector or DetectorSettings()
        calibration = calibration or CalibrationSettings()
        tracker = tracker or TrackerSettings()
        check_layout(arena, robots)
        if policy is None:
            policy = CameraPosePolicy.FIXED if camera_pose is not None else CameraPosePolicy.KEEP_LAST
        if policy is CameraPosePolicy.FIXED and camera_pose is None:
            raise CalibrationError("camera pose policy 'fixed' needs a camera pose (CAL.yaml)")
        self.camera = camera
        self.arena = arena
        self.robots = robots
        self.policy = policy
        self.detector_settings = detector
        self.calibration_settings = calibration
        self.settings = tracker
        self.detector = MarkerDetector(arena.dictionary, detector)
        self.camera_pose = camera_pose
        self._by_marker = robots.by_marker()
        self._obstacle_markers = robots.obstacles_by_marker()
        self._tracks: dict[str, _Track] = {}
        self._frame = -1
        self._last_full = -(10**9)

    def reset(self) -> None:
        """Forget the tracked windows (not a fixed camera pose)."""
        self._tracks.clear()
        self._last_full = -(10**9)

    # -- windows --------------------------------------------------------------------------------------

    def _windows(self) -> list[Window]:
        s = self.settings
        out = []
        for t in self._tracks.values():
            gap = self._frame - t.frame
            pred = t.corners_px + gap * t.velocity_px
            m = s.roi_margin_px + s.roi_speed_margin * gap * float(np.linalg.norm(t.velocity_px))
            lo = np.minimum(pred.min(axis=0), t.corners_px.min(axis=0)) - m
            hi = np.maximum(pred.max(axis=0), t.corners_px.max(axis=0)) + m
            out.append(
                (
                    math.floor(lo[0]),
                    math.floor(lo[1]),
                    math.ceil(hi[0]) + 1,
                    math.ceil(hi[1]) + 1,
                )
            )
        return out

    def _want_full(self) -> bool:
        s = self.settings
        since = self._frame - self._last_full
        if not s.roi_tracking or not self._tracks:
            return True
        if self.policy is CameraPosePolicy.EACH_FRAME or self.camera_pose is None:
            return True
        if since >= s.full_search_period_frames:
            return True
        tracked = sum(1 for r in self.robots.robots if r.robot_id in self._tracks)
        return tracked < len(self.robots.robots) and since >= s.lost_search_period_frames

    # -- frames ---------------------------------------------------------------------------------------

    def process(self, image: NDArray[np.generic]) -> FrameResult:
        """Track the robots in one frame.

        Parameters
        ----------
        image : ndarray, shape (H, W) or (H, W, 3), uint8
            Grey or BGR, of the camera calibration's size.

        Returns
        -------
        FrameResult

        Raises
        ------
        ImageError
            If the array is not a uint8 grey or BGR image.
        ImageSizeError
            If its size differs from the camera calibration's.
        """
        t0 = time.perf_counter()
        gray = to_gray(image)
        self.camera.check_image(gray.shape)
        self._frame += 1
        full = self._want_full()
        detections = (
            self.detector.detect(gray) if full else self.detector.detect_windows(gray, self._windows())
        )
        result = self._evaluate(detections, full)
        lost_tracked = any(r in self._tracks for r in result.missing) or any(
            o.robot_id in self._tracks and o.robot_id not in result.obstacles for o in self.robots.obstacles
        )
        if not full and lost_tracked:  # a tracked robot left its window: search the whole frame now
            detections = self.detector.detect(gray)
            full = True
            result = self._evaluate(detections, full)
        if full:
            self._last_full = self._frame
        self._update_tracks(result)
        return replace(result, processing_s=time.perf_counter() - t0)

    def _camera_pose_for(
        self, detections: list[MarkerDetection], full: bool
    ) -> tuple[CameraPose | None, PoseSource, PoseErrors | None, tuple[int, ...], str | None]:
        obs, _dup = floor_observations(self.arena, detections)
        seen = tuple(obs)
        if self.policy is CameraPosePolicy.FIXED:
            assert self.camera_pose is not None
            errs = (
                evaluate_pose(self.camera, self.camera_pose, self.arena, obs, self.detector_settings)
                if obs
                else None
            )
            return self.camera_pose, PoseSource.FIXED, errs, seen, None
        if not full:
            src = PoseSource.PREVIOUS if self.camera_pose is not None else PoseSource.NONE
            return self.camera_pose, src, None, seen, None
        try:
            res = solve_camera_pose(
                self.camera, self.arena, detections, self.calibration_settings, self.detector_settings
            )
        except CalibrationError as ex:
            if self.policy is CameraPosePolicy.KEEP_LAST and self.camera_pose is not None:
                errs = (
                    evaluate_pose(self.camera, self.camera_pose, self.arena, obs, self.detector_settings)
                    if obs
                    else None
                )
                return self.camera_pose, PoseSource.PREVIOUS, errs, seen, str(ex)
            return None, PoseSource.NONE, None, seen, str(ex)
        self.camera_pose = res.pose
        return res.pose, PoseSource.THIS_FRAME, res.errors, seen, None

    def _evaluate(self, detections: list[MarkerDetection], full: bool) -> FrameResult:
        pose, source, errs, floor_seen, message = self._camera_pose_for(detections, full)
        groups: dict[int, list[MarkerDetection]] = defaultdict(list)
        unknown = set()
        for d in detections:
            if d.marker_id in self._by_marker or d.marker_id in self._obstacle_markers:
                groups[d.marker_id].append(d)
            elif d.marker_id not in self.arena.floor_ids:
                unknown.add(d.marker_id)
        poses: dict[str, RobotPose] = {}
        missing: dict[str, MissingReason] = {}
        obstacles: dict[str, RobotPose] = {}
        for r in self.robots.markers:
            found = groups.get(r.marker_id, [])
            if r.is_obstacle:  # found, or nothing: an obstacle marker out of view is not missing
                if len(found) == 1 and pose is not None:
                    p = self._locate(pose, r, found[0].corners_px)
                    if isinstance(p, RobotPose):
                        obstacles[r.robot_id] = p
                continue
            if not found:
                missing[r.robot_id] = MissingReason.NOT_SEEN
                continue
            if len(found) > 1:
                missing[r.robot_id] = MissingReason.DUPLICATE_MARKER
                continue
            if pose is None:
                missing[r.robot_id] = MissingReason.NO_CAMERA_POSE
                continue
            located = self._locate(pose, r, found[0].corners_px)
            if isinstance(located, MissingReason):
                missing[r.robot_id] = located
                continue
            poses[r.robot_id] = located
        return FrameResult(
            poses=poses,
            missing=missing,
            search=SearchMode.FULL if full else SearchMode.WINDOWS,
            pose_source=source,
            camera_pose=pose,
            floor_errors=errs,
            floor_markers_seen=floor_seen,
            calibration_message=message,
            unknown_ids=tuple(sorted(unknown)),
            detections=detections,
            obstacles=obstacles,
        )

    def _locate(
        self, pose: CameraPose, r: RobotMarker, corners: NDArray[np.float64]
    ) -> RobotPose | MissingReason:
        """The floor pose of marker ``r`` from its corners, or why it is not usable."""
        try:
            fit = locate_marker(
                self.camera, pose, corners, r.marker_size_m, r.marker_height_m, self.detector_settings
            )
        except GeometryError:
            return MissingReason.BAD_GEOMETRY
        if abs(fit.scale - 1.0) > self.settings.max_marker_size_error:
            return MissingReason.SIZE_MISMATCH
        return RobotPose(
            r.robot_id,
            float(fit.center[0]),
            float(fit.center[1]),
            fit.theta_rad,
            r.marker_id,
            corners,
            fit.scale,
            fit.residual_m,
        )

    def _update_tracks(self, result: FrameResult) -> None:
        seen = {**result.poses, **result.obstacles}
        for rid in list(self._tracks):
            if rid not in seen:
                del self._tracks[rid]
        for rid, p in seen.items():
            old = self._tracks.get(rid)
            if old is not None and old.frame == self._frame - 1:
                vel = (p.corners_px - old.corners_px).mean(axis=0)
            else:
                vel = np.zeros(2)
            self._tracks[rid] = _Track(p.corners_px, np.asarray(vel), self._frame)
