"""The JSON of ``/tracker/status`` and the rolling statistics in it (pure: no ROS).

One status message per processed frame, and a heartbeat when no frame comes (camera disconnected,
ended, or waiting), so a subscriber always knows the camera's state. Fields::

    {"stamp_ns": 1700000000123456789,      # capture stamp of the frame (null in a heartbeat)
     "frame": "frame_0007.png",            # file name or frame number
     "camera_state": "streaming",          # sources.CameraState
     "source": {...},                      # source details (kind, reconnect attempts, last error...)
     "frame_rate_hz": 29.8,                # processed frames per second over the last few seconds
     "latency_ms": {"last": 4.1, "median": 3.9, "p95": 6.0},     # capture stamp -> poses published
     "processing_ms": {"last": 2.2, "median": 2.0, "p95": 3.1},  # detection + geometry only
     "search": "windows",                  # tracker.SearchMode
     "seen": ["jetbot1", "jetbot2"],
     "missing": ["jetbot3"],
     "missing_reasons": {"jetbot3": "not_seen"},
     "camera_pose": "fixed",               # tracker.PoseSource
     "reprojection_rms_px": 0.08,          # floor markers under the camera pose, from the last
     "floor_rms_mm": 0.3,                  #   whole-frame search ...
     "reprojection_age_frames": 12,        #   ... this many frames ago (0: this frame)
     "floor_markers_seen": [40, 41],
     "calibration_message": null,
     "unknown_marker_ids": [],
     "error": null}                        # why a frame could not be processed

Entry points
------------
:class:`RollingStats`, :class:`RateMeter`
    Median / p95 over a window, frames per second over a time window.
:func:`frame_status`, :func:`heartbeat_status`
    The status mappings.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np

from .calibration import PoseErrors
from .sources import CameraState
from .tracker import FrameResult


class RollingStats:
    """Median and 95th percentile of the last ``size`` values."""

    def __init__(self, size: int = 200) -> None:
        self._values: deque[float] = deque(maxlen=size)

    def add(self, value: float) -> None:
        self._values.append(float(value))

    def summary(self, digits: int = 2) -> dict[str, float | None]:
        """``{"last", "median", "p95"}`` (None when empty)."""
        if not self._values:
            return {"last": None, "median": None, "p95": None}
        v = np.asarray(self._values)
        return {
            "last": round(float(v[-1]), digits),
            "median": round(float(np.median(v)), digits),
            "p95": round(float(np.percentile(v, 95)), digits),
        }


class RateMeter:
    """Events per second over the last ``window_s`` seconds (monotonic clock)."""

    def __init__(self, window_s: float = 3.0) -> None:
        self.window_s = window_s
        self._times: deque[float] = deque()

    def tick(self, now_s: float | None = None) -> None:
        self._times.append(time.monotonic() if now_s is None else now_s)

    def rate_hz(self, now_s: float | None = None) -> float:
        now = time.monotonic() if now_s is None else now_s
        while self._times and now - self._times[0] > self.window_s:
            self._times.popleft()
        if len(self._times) < 2:
            return 0.0
        span = self._times[-1] - self._times[0]
        return (len(self._times) - 1) / span if span > 0 else 0.0


def frame_status(
    result: FrameResult | None,
    robot_ids: tuple[str, ...],
    *,
    stamp_ns: int,
    frame: str,
    camera_state: CameraState,
    source: Mapping[str, Any],
    frame_rate_hz: float,
    latency_ms: Mapping[str, float | None],
    processing_ms: Mapping[str, float | None],
    error: str | None = None,
    earlier_floor_errors: tuple[PoseErrors, int] | None = None,
) -> dict[str, Any]:
    """Status of one frame (``result`` None: the frame could not be processed, see ``error``).

    ``earlier_floor_errors`` (errors, frames ago) fills the reprojection fields when this frame had no
    whole-frame search.
    """
    if result is None:
        seen: list[str] = []
        missing = list(robot_ids)
        reasons = {r: "frame_error" for r in robot_ids}
        extra: dict[str, Any] = {
            "search": None,
            "camera_pose": None,
            "reprojection_rms_px": None,
            "floor_rms_mm": None,
            "reprojection_age_frames": None,
            "floor_markers_seen": [],
            "calibration_message": None,
            "unknown_marker_ids": [],
        }
    else:
        seen = sorted(result.poses)
        missing = sorted(result.missing)
        reasons = {r: result.missing[r].value for r in missing}
        fe, age = result.floor_errors, 0
        if fe is None and earlier_floor_errors is not None:
            fe, age = earlier_floor_errors
        extra = {
            "search": result.search.value,
            "camera_pose": result.pose_source.value,
            "reprojection_rms_px": round(fe.rms_px, 4) if fe else None,
            "floor_rms_mm": round(fe.floor_rms_mm, 3) if fe else None,
            "reprojection_age_frames": age if fe else None,
            "floor_markers_seen": list(result.floor_markers_seen),
            "calibration_message": result.calibration_message,
            "unknown_marker_ids": list(result.unknown_ids),
        }
    return {
        "stamp_ns": int(stamp_ns),
        "frame": frame,
        "camera_state": camera_state.value,
        "source": dict(source),
        "frame_rate_hz": round(frame_rate_hz, 2),
        "latency_ms": dict(latency_ms),
        "processing_ms": dict(processing_ms),
        "seen": seen,
        "missing": missing,
        "missing_reasons": reasons,
        **extra,
        "error": error,
    }


def heartbeat_status(
    robot_ids: tuple[str, ...],
    *,
    camera_state: CameraState,
    source: Mapping[str, Any],
    frame_rate_hz: float,
    seconds_since_frame: float | None,
) -> dict[str, Any]:
    """Status while no frame arrives: every robot missing, the camera state and source details."""
    return {
        "stamp_ns": None,
        "frame": None,
        "camera_state": camera_state.value,
        "source": dict(source),
        "frame_rate_hz": round(frame_rate_hz, 2),
        "seconds_since_frame": None if seconds_since_frame is None else round(seconds_since_frame, 3),
        "seen": [],
        "missing": list(robot_ids),
        "missing_reasons": {r: "no_frame" for r in robot_ids},
        "error": None,
    }
