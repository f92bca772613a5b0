"""The floor-plane homography baseline (what the reference lab did), for comparison only.

One homography from the floor markers' image corners to their floor positions maps every robot
marker as if it lay on the floor. A marker at height ``h`` under a camera at height ``H`` is then
placed ``h / (H - h)`` times its horizontal distance from the camera's foot point too far out: with
``H = 3.2 m`` and ``h = 0.10 m``, 3 m from the centre that is about 10 cm.

Entry points
------------
:func:`floor_homography`
    Homography from (optionally undistorted) image points to floor x, y, from the floor markers seen.
:func:`homography_robot_positions`
    Robot positions under that homography (centre of the four mapped corners).
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

from .calibration import floor_observations
from .camera import CameraModel
from .config import ArenaConfig, RobotsConfig
from .detection import MarkerDetection
from .exceptions import CalibrationError
from .geometry import apply_homography


def _image_points(camera: CameraModel, px: NDArray[np.float64], undistort: bool) -> NDArray[np.float64]:
    return camera.undistort(px) if undistort else np.asarray(px, dtype=np.float64)


def floor_homography(
    camera: CameraModel, arena: ArenaConfig, detections: Sequence[MarkerDetection], undistort: bool = True
) -> NDArray[np.float64]:
    """Least-squares homography from image points to floor ``(x, y)``, m.

    Parameters
    ----------
    camera : CameraModel
    arena : ArenaConfig
    detections : sequence of MarkerDetection
        One frame's detections; the floor markers among them are used (all four corners).
    undistort : bool
        Map undistorted normalised coordinates (isolates the height error) instead of raw pixels
        (what a plain ``cv2.findHomography`` on the raw image does, which adds the lens distortion).

    Returns
    -------
    ndarray, shape (3, 3)

    Raises
    ------
    CalibrationError
        With fewer than 2 floor markers seen.
    """
    obs, _ = floor_observations(arena, detections)
    if len(obs) < 2:
        raise CalibrationError(f"the floor homography needs >= 2 floor markers, saw {len(obs)}")
    src = np.vstack([_image_points(camera, d.corners_px, undistort) for d in obs.values()])
    dst = np.vstack([arena.floor_marker(i).corners_world()[:, :2] for i in obs])  # type: ignore[union-attr]
    h, _ = cv2.findHomography(src, dst, 0)
    if h is None:
        raise CalibrationError("cv2.findHomography failed on the floor markers seen")
    return np.asarray(h, dtype=np.float64)


def homography_robot_positions(
    camera: CameraModel,
    homography: NDArray[np.float64],
    robots: RobotsConfig,
    detections: Sequence[MarkerDetection],
    undistort: bool = True,
) -> dict[str, NDArray[np.float64]]:
    """Robot positions ``(x, y)`` (m) the floor homography gives, for robots seen exactly once."""
    by_marker = robots.by_marker()
    counts: dict[int, int] = {}
    for d in detections:
        counts[d.marker_id] = counts.get(d.marker_id, 0) + 1
    out = {}
    for d in detections:
        r = by_marker.get(d.marker_id)
        if r is not None and counts[d.marker_id] == 1:
            xy = apply_homography(homography, _image_points(camera, d.corners_px, undistort))
            out[r.robot_id] = np.asarray(xy.mean(axis=0))
    return out
