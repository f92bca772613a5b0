"""Annotated images: what the calibration and the tracker found, drawn on the frame (pure: no ROS).

Entry points
------------
:func:`draw_calibration`
    Detected floor markers, their reprojected corners under the solved pose, the world axes and a
    text line with the reprojection error.
:func:`draw_tracking`
    Robot markers with their id, position and heading arrow, the missing robots and the frame's state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

from .calibration import CalibrationResult
from .camera import CameraModel, CameraPose
from .config import ArenaConfig
from .detection import MarkerDetection
from .geometry import pose_to_marker_corners
from .tracker import FrameResult

_GREEN = (0, 200, 0)
_RED = (0, 0, 255)
_BLUE = (255, 80, 0)
_YELLOW = (0, 220, 255)
_MAGENTA = (255, 0, 255)
_FONT = cv2.FONT_HERSHEY_SIMPLEX


def to_bgr(image: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """A BGR copy of a grey or BGR uint8 image."""
    if image.ndim == 2:
        return np.asarray(cv2.cvtColor(image, cv2.COLOR_GRAY2BGR), dtype=np.uint8)
    return np.asarray(image.copy(), dtype=np.uint8)


def _scale(image: NDArray[np.uint8]) -> float:
    """Line and text scale: 1 at 1920 px wide."""
    return max(0.4, image.shape[1] / 1920.0)


def _poly(img: NDArray[np.uint8], pts: NDArray[np.float64], color: tuple[int, int, int], t: int) -> None:
    cv2.polylines(img, [np.round(pts * 16).astype(np.int32)], True, color, t, cv2.LINE_AA, 4)


def draw_world_axes(
    img: NDArray[np.uint8], camera: CameraModel, pose: CameraPose, length_m: float = 1.0, thickness: int = 2
) -> None:
    """Draw the world x (red) and y (green) axes and a 0.5 m grid dot pattern on the floor, in place."""
    origin = np.zeros((1, 3))
    for axis, color in ((np.array([[length_m, 0, 0]]), _RED), (np.array([[0, length_m, 0]]), _GREEN)):
        pts = np.vstack([origin + t * axis for t in np.linspace(0, 1, 20)])
        uv = camera.project(pose, pts)
        cv2.polylines(img, [np.round(uv * 16).astype(np.int32)], False, color, thickness, cv2.LINE_AA, 4)
    for x in np.arange(-3.5, 3.51, 0.5):
        for y in np.arange(-1.5, 1.51, 0.5):
            u, v = camera.project(pose, [[x, y, 0.0]])[0]
            if 0 <= u < img.shape[1] and 0 <= v < img.shape[0]:
                cv2.circle(img, (round(u), round(v)), max(1, thickness), _YELLOW, -1, cv2.LINE_AA)


def draw_calibration(
    image: NDArray[np.uint8],
    camera: CameraModel,
    arena: ArenaConfig,
    detections: Sequence[MarkerDetection],
    result: CalibrationResult | None,
    message: str | None = None,
) -> NDArray[np.uint8]:
    """Overlay of a calibration: detected markers (green: used, red: rejected, blue: others),
    reprojected floor-marker corners (magenta crosses), world axes and the error figures.

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
    """
    img = to_bgr(image)
    s = _scale(img)
    t = max(1, round(2 * s))
    used = set(result.markers_used) if result else set()
    rejected = set(result.markers_rejected) if result else set()
    for d in detections:
        color = _GREEN if d.marker_id in used else _RED if d.marker_id in rejected else _BLUE
        _poly(img, d.corners_px, color, t)
        c = d.corners_px[0]
        cv2.putText(
            img, str(d.marker_id), (round(c[0]), round(c[1]) - 4), _FONT, 0.6 * s, color, t, cv2.LINE_AA
        )
    if result is not None:
        for m in arena.floor_markers:
            for u, v in camera.project(result.pose, m.corners_world()):
                cv2.drawMarker(
                    img, (round(u), round(v)), _MAGENTA, cv2.MARKER_CROSS, round(10 * s), 1, cv2.LINE_AA
                )
        draw_world_axes(img, camera, result.pose, 1.0, t)
        e = result.errors
        text = (
            f"floor markers {list(result.markers_used)}  reprojection RMS {e.rms_px:.3f} px "
            f"(max {e.max_px:.3f})  on floor RMS {e.floor_rms_mm:.2f} mm (max {e.floor_max_mm:.2f})"
        )
    else:
        text = message or "no camera pose"
    cv2.putText(
        img, text, (round(20 * s), round(40 * s)), _FONT, 0.8 * s, (255, 255, 255), t + 2, cv2.LINE_AA
    )
    cv2.putText(img, text, (round(20 * s), round(40 * s)), _FONT, 0.8 * s, (0, 0, 0), t, cv2.LINE_AA)
    return img


def draw_tracking(
    image: NDArray[np.uint8],
    camera: CameraModel,
    result: FrameResult,
    heights_m: dict[str, float],
    sizes_m: dict[str, float],
) -> NDArray[np.uint8]:
    """Overlay of one tracked frame: each robot's detected corners, fitted square (reprojected) and
    heading arrow with its id and pose; a status line with the missing robots.

    Parameters
    ----------
    image : ndarray, shape (H, W) or (H, W, 3), uint8
    camera : CameraModel
    result : FrameResult
    heights_m, sizes_m : dict robot id -> float, m
        Marker heights and sizes (to reproject the fitted squares).

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
    """
    img = to_bgr(image)
    s = _scale(img)
    t = max(1, round(2 * s))
    for rid, p in result.poses.items():
        _poly(img, p.corners_px, _GREEN, t)
        if result.camera_pose is not None:
            h, size = heights_m[rid], sizes_m[rid]
            fitted = camera.project(
                result.camera_pose, pose_to_marker_corners(p.x_m, p.y_m, p.theta_rad, size, h)
            )
            _poly(img, fitted, _MAGENTA, 1)
            tip = [p.x_m + 2 * size * math.cos(p.theta_rad), p.y_m + 2 * size * math.sin(p.theta_rad), h]
            a, b = camera.project(result.camera_pose, [[p.x_m, p.y_m, h], tip])
            cv2.arrowedLine(
                img, (round(a[0]), round(a[1])), (round(b[0]), round(b[1])), _RED, t, cv2.LINE_AA, 0, 0.3
            )
        c = p.corners_px.max(axis=0)
        label = f"{rid} ({p.x_m:.3f}, {p.y_m:.3f}, {math.degrees(p.theta_rad):.1f} deg)"
        cv2.putText(img, label, (round(c[0]) + 4, round(c[1])), _FONT, 0.5 * s, _YELLOW, t, cv2.LINE_AA)
    missing = ", ".join(f"{rid}: {why.value}" for rid, why in result.missing.items()) or "none"
    text = f"search {result.search.value}  camera pose {result.pose_source.value}  missing: {missing}"
    cv2.putText(
        img, text, (round(20 * s), round(40 * s)), _FONT, 0.7 * s, (255, 255, 255), t + 2, cv2.LINE_AA
    )
    cv2.putText(img, text, (round(20 * s), round(40 * s)), _FONT, 0.7 * s, (0, 0, 0), t, cv2.LINE_AA)
    return img
