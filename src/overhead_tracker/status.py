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
     "intrinsics": {"source": "file", "file": "camera.yaml", "camera_name": "overhead", ...},
     "stamp_source": "driver",             # sources.StampSource of this frame
     "error": null}                        # why a frame could not be processed

``source`` holds the source's own details; a grabbed source (device, paced folder or video) adds
``grabbed``, ``dropped`` (frames replaced by a newer one before they were processed) and
``capture_rate_hz``; a device adds ``stamp_source``, ``driver_stamps`` and ``capture_latency_s``.

The same facts, with a level, go to ``/diagnostics`` once a second (:func:`tracker_health`,
:func:`tracker_report`): STALE when no frame came for ``stale_after_s`` (or none yet) or the intrinsics have
not arrived yet (``camera_info_topic``), ERROR for a disconnected camera, unusable intrinsics, a frame
that could not be processed or no camera pose, WARN for robots not seen or a latency above
``max_latency_ms``, OK otherwise.

Entry points
------------
:class:`RollingStats`, :class:`RateMeter`
    Median / p95 over a window, frames per second over a time window.
:func:`frame_status`, :func:`heartbeat_status`
    The status mappings.
:func:`tracker_health`, :func:`tracker_report`
    The diagnostics level and message of a status, and the whole ``DiagnosticReport``.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from formation_msgs_py.diagnostics import DiagnosticReport, Level, worst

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
    intrinsics: Mapping[str, Any] | None = None,
    stamp_source: str | None = None,
    missing_reason: str = "frame_error",
) -> dict[str, Any]:
    """Status of one frame (``result`` None: the frame could not be processed, see ``error``).

    ``earlier_floor_errors`` (errors, frames ago) fills the reprojection fields when this frame had no
    whole-frame search; ``missing_reason`` is every robot's reason when ``result`` is None
    (``frame_error``, or ``no_intrinsics`` while the camera's intrinsics have not arrived).
    """
    if result is None:
        seen: list[str] = []
        missing = list(robot_ids)
        reasons = {r: missing_reason for r in robot_ids}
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
        "intrinsics": dict(intrinsics or {}),
        "stamp_source": stamp_source,
        "error": error,
    }


def heartbeat_status(
    robot_ids: tuple[str, ...],
    *,
    camera_state: CameraState,
    source: Mapping[str, Any],
    frame_rate_hz: float,
    seconds_since_frame: float | None,
    intrinsics: Mapping[str, Any] | None = None,
    error: str | None = None,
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
        "intrinsics": dict(intrinsics or {}),
        "error": error,
    }


def tracker_health(
    status: Mapping[str, Any],
    robot_ids: Sequence[str],
    *,
    seconds_since_frame: float | None,
    stale_after_s: float,
    max_latency_ms: float,
) -> tuple[Level, str]:
    """Diagnostics level and message of the tracker, from its latest status.

    Parameters
    ----------
    status : mapping
        The latest :func:`frame_status` (or :func:`heartbeat_status` before any frame).
    robot_ids : sequence of str
        The robots tracked.
    seconds_since_frame : float or None
        Time since the last frame was processed (None: none yet), s.
    stale_after_s : float
        No frame for longer than this is ``STALE``, s.
    max_latency_ms : float
        A frame-to-publish latency p95 above this is ``WARN``, ms.

    Returns
    -------
    (Level, str)
        The worst of every condition found, and their messages joined by ``; ``.
    """
    items: list[tuple[Level, str]] = []
    state = str(status.get("camera_state"))
    source = status.get("source") or {}
    if state == CameraState.DISCONNECTED.value:
        why = source.get("last_error") or "reads fail"
        items.append((Level.ERROR, f"camera disconnected ({why}); reopening"))
    intr = status.get("intrinsics") or {}
    if intr.get("error"):
        items.append((Level.ERROR, f"intrinsics: {intr['error']}"))
    if seconds_since_frame is None:
        items.append((Level.STALE, f"no frame yet (camera {state})"))
    elif seconds_since_frame > stale_after_s:
        items.append((Level.STALE, f"no frame for {seconds_since_frame:.1f} s (camera {state})"))
    else:
        reasons: Mapping[str, str] = status.get("missing_reasons") or {}
        missing = [r for r in robot_ids if r in (status.get("missing") or [])]
        if missing and all(reasons.get(r) == "no_intrinsics" for r in missing) and not intr.get("error"):
            items.append(
                (Level.STALE, f"frames are not tracked: {status.get('error') or 'no intrinsics yet'}")
            )
        elif status.get("error") and not intr.get("error"):
            items.append((Level.ERROR, f"last frame: {status['error']}"))
        elif status.get("camera_pose") == "none" or any(reasons.get(r) == "no_camera_pose" for r in missing):
            why = status.get("calibration_message") or "not enough floor markers"
            items.append((Level.ERROR, f"no camera pose: {why}"))
        elif missing:
            items.append(
                (Level.WARN, f"{len(missing)} of {len(robot_ids)} robots not seen: {', '.join(missing)}")
            )
        p95 = (status.get("latency_ms") or {}).get("p95")
        if p95 is not None and p95 > max_latency_ms:
            items.append((Level.WARN, f"frame-to-publish latency p95 {p95:.0f} ms > {max_latency_ms:g} ms"))
    if not items:
        rate = status.get("frame_rate_hz") or 0.0
        return Level.OK, f"tracking {len(robot_ids)} robots at {rate:.1f} Hz"
    level = worst(lv for lv, _ in items)
    return level, "; ".join(m for _, m in items)


def tracker_report(
    status: Mapping[str, Any],
    robot_ids: Sequence[str],
    *,
    name: str,
    hardware_id: str,
    seconds_since_frame: float | None,
    stale_after_s: float,
    max_latency_ms: float,
) -> DiagnosticReport:
    """The tracker's ``DiagnosticStatus``: :func:`tracker_health` and the status's key figures."""
    level, message = tracker_health(
        status,
        robot_ids,
        seconds_since_frame=seconds_since_frame,
        stale_after_s=stale_after_s,
        max_latency_ms=max_latency_ms,
    )
    src = status.get("source") or {}
    lat = status.get("latency_ms") or {}
    proc = status.get("processing_ms") or {}
    intr = status.get("intrinsics") or {}
    stale = seconds_since_frame is None or seconds_since_frame > stale_after_s
    missing = list(robot_ids) if stale else [r for r in robot_ids if r in (status.get("missing") or [])]
    values: dict[str, object] = {
        "source": src.get("kind"),
        "camera_state": status.get("camera_state"),
        "intrinsics_source": intr.get("source"),
        "intrinsics": intr.get("file") or intr.get("topic"),
        "frame_rate_hz": status.get("frame_rate_hz"),
        "capture_rate_hz": src.get("capture_rate_hz"),
        "frames_dropped": src.get("dropped"),
        "latency_ms_median": lat.get("median"),
        "latency_ms_p95": lat.get("p95"),
        "processing_ms_median": proc.get("median"),
        "seconds_since_frame": None if seconds_since_frame is None else round(seconds_since_frame, 3),
        "robots_missing": missing,
        "robots_seen": [] if stale else list(status.get("seen") or []),
        "stamp_source": status.get("stamp_source") or src.get("stamp_source"),
        "camera_pose": status.get("camera_pose"),
        "reprojection_rms_px": status.get("reprojection_rms_px"),
    }
    return DiagnosticReport(name=name, hardware_id=hardware_id, level=level, message=message, values=values)
