"""Offline tracking of an image folder into JSON lines (pure: no ROS).

One line per frame, in file-name order::

    {"frame": "f_0001.png", "poses": {"jetbot1": [x_m, y_m, theta_rad]}, "missing": ["jetbot2"],
     "reasons": {"jetbot2": "not_seen"}, "camera_pose": "fixed", "reprojection_rms_px": 0.07}

A file that cannot be decoded gives all robots missing (reason ``frame_error``) and an ``"error"``
field; a robot whose marker id is seen twice is missing with reason ``duplicate_marker_id``; without
a camera pose file, the pose is solved from each frame's floor markers (``"camera_pose":
"this_frame"``), and a frame without enough of them has every robot missing (``no_camera_pose``)
with the reason in ``"calibration_message"``. A frame whose size differs from the camera calibration
is a configuration error (:class:`~overhead_tracker.exceptions.ImageSizeError`), not a line.

Entry points
------------
:func:`track_files`
    Iterate over (file, record) pairs.
:func:`frame_record`
    The JSON record of one :class:`~overhead_tracker.tracker.FrameResult`.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from .exceptions import ImageError
from .inputs import Inputs
from .sources import read_image
from .tracker import CameraPosePolicy, FrameResult, MissingReason, Tracker


def frame_record(name: str, result: FrameResult, decimals: int = 6) -> dict[str, Any]:
    """The JSON-ready record of one frame: positions (m) and headings (rad) rounded to ``decimals``."""
    rec: dict[str, Any] = {
        "frame": name,
        "poses": {rid: [round(v, decimals) for v in p.as_list()] for rid, p in sorted(result.poses.items())},
        "missing": sorted(result.missing),
        "reasons": {rid: result.missing[rid].value for rid in sorted(result.missing)},
        "camera_pose": result.pose_source.value,
        "reprojection_rms_px": round(result.floor_errors.rms_px, 4) if result.floor_errors else None,
    }
    if result.calibration_message:
        rec["calibration_message"] = result.calibration_message
    return rec


def error_record(name: str, robot_ids: Sequence[str], error: str) -> dict[str, Any]:
    """The record of a frame that could not be read: every robot missing, and the error."""
    return {
        "frame": name,
        "poses": {},
        "missing": sorted(robot_ids),
        "reasons": {rid: MissingReason.FRAME_ERROR.value for rid in sorted(robot_ids)},
        "error": error,
    }


def track_files(
    files: Sequence[Path], inputs: Inputs, track_windows: bool = False
) -> Iterator[tuple[Path, dict[str, Any]]]:
    """Track every file and yield ``(file, record)``.

    Parameters
    ----------
    files : sequence of Path
        Sorted by the caller (see :func:`overhead_tracker.sources.expand_images`).
    inputs : Inputs
        With ``camera_pose`` None, the pose is solved from each frame's floor markers.
    track_windows : bool
        Search windows around the last poses (for frame sequences); default: the whole of every frame.

    Raises
    ------
    ImageSizeError
        For a frame whose size differs from the camera calibration.
    """
    s = inputs.settings
    tracker_settings = s.tracker if track_windows else replace(s.tracker, roi_tracking=False)
    policy = CameraPosePolicy.FIXED if inputs.camera_pose is not None else CameraPosePolicy.EACH_FRAME
    tracker = Tracker(
        inputs.camera,
        inputs.arena,
        inputs.robots,
        inputs.camera_pose,
        policy,
        s.detector,
        s.calibration,
        tracker_settings,
    )
    for f in files:
        try:
            image = read_image(f)
        except ImageError as ex:
            yield f, error_record(f.name, inputs.robots.ids, str(ex))
            continue
        inputs.camera.check_image(image.shape, f"frame {f.name}")
        yield f, frame_record(f.name, tracker.process(image))
