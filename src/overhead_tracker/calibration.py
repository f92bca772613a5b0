"""The camera's pose over the floor, solved from the fixed floor markers, and its file format.

The pose is solved with ``cv2.solvePnPGeneric(SOLVEPNP_IPPE)`` on all four corners of every floor
marker seen (the solution with the camera above the floor and the smaller error is kept), refined with
``cv2.solvePnPRefineLM``; a floor marker whose own reprojection error is far above the others (moved or
misplaced) is dropped and the pose solved again while enough markers remain.

What the solve needs (:class:`~overhead_tracker.settings.CalibrationSettings`): at least
``min_floor_markers`` (default 3) distinct floor markers whose centres are not close to one line
(smaller principal standard deviation of the centres >= ``min_spread_m``, default 0.3 m). A floor
marker id seen twice in one frame is not used.

``CAL.yaml`` (written by ``overhead-calibrate``, read with :func:`load_camera_pose`)::

    camera_name: synthetic_overhead
    image_width: 1920            # must match the camera calibration
    image_height: 1080
    rvec: [3.14, 0.0, 0.0]       # world -> camera rotation R as a Rodrigues vector, rad
    tvec: [0.0, 0.0, 3.2]        # world origin in the camera frame t, m  (X_c = R X_w + t)
    camera_center_m: [0, 0, 3.2] # informational: -R^T t
    reprojection_rms_px: 0.05    # informational: the solve's quality
    reprojection_max_px: 0.12
    floor_rms_mm: 0.2
    floor_max_mm: 0.5
    markers_used: [40, 41, 42]
    markers_rejected: []

Entry points
------------
:func:`solve_camera_pose`
    :class:`CalibrationResult` from the detections of one frame.
:func:`evaluate_pose`
    Reprojection errors (px and mm on the floor) of a given pose against the floor markers seen.
:func:`save_calibration`, :func:`load_camera_pose`, :func:`camera_pose_from_mapping`
    The ``CAL.yaml`` format.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml
from numpy.typing import NDArray

from ._validate import as_int, as_vector, check_keys, load_yaml, write_text
from .camera import CameraModel, CameraPose, intersect_rays_with_plane
from .config import ArenaConfig
from .detection import MarkerDetection
from .exceptions import (
    CalibrationError,
    ConfigError,
    GeometryError,
    ImageSizeError,
    NotEnoughFloorMarkersError,
)
from .settings import CalibrationSettings, DetectorSettings

_CAL_KEYS = {
    "camera_name",
    "image_width",
    "image_height",
    "rvec",
    "tvec",
    "camera_center_m",
    "reprojection_rms_px",
    "reprojection_max_px",
    "floor_rms_mm",
    "floor_max_mm",
    "markers_used",
    "markers_rejected",
}


@dataclass(frozen=True)
class PoseErrors:
    """Reprojection errors of a camera pose against floor-marker corners.

    Attributes
    ----------
    rms_px, max_px : float
        RMS and largest distance between detected and projected corners, px.
    floor_rms_mm, floor_max_mm : float
        RMS and largest distance on the floor between the known corners and the detected corners'
        viewing rays intersected with the floor, mm.
    per_marker_rms_px : tuple of (marker id, rms px)
    per_marker_max_px : tuple of (marker id, largest corner error px)
    """

    rms_px: float
    max_px: float
    floor_rms_mm: float
    floor_max_mm: float
    per_marker_rms_px: tuple[tuple[int, float], ...]
    per_marker_max_px: tuple[tuple[int, float], ...]


@dataclass(frozen=True)
class CalibrationResult:
    """A solved camera pose and how well it fits.

    Attributes
    ----------
    pose : CameraPose
    errors : PoseErrors
        Over the markers used.
    markers_used : tuple of int
    markers_rejected : tuple of int
        Floor markers seen but dropped as outliers or ambiguous (seen twice).
    """

    pose: CameraPose
    errors: PoseErrors
    markers_used: tuple[int, ...]
    markers_rejected: tuple[int, ...] = field(default=())


def floor_observations(
    arena: ArenaConfig, detections: Sequence[MarkerDetection]
) -> tuple[dict[int, MarkerDetection], list[int]]:
    """Floor-marker detections usable for the solve, and the floor ids seen more than once (unusable)."""
    counts = Counter(d.marker_id for d in detections if d.marker_id in arena.floor_ids)
    dup = sorted(i for i, n in counts.items() if n > 1)
    obs = {d.marker_id: d for d in detections if counts.get(d.marker_id) == 1}
    return dict(sorted(obs.items())), dup


def evaluate_pose(
    camera: CameraModel,
    pose: CameraPose,
    arena: ArenaConfig,
    observations: Mapping[int, MarkerDetection],
    detector: DetectorSettings | None = None,
) -> PoseErrors:
    """Reprojection errors of ``pose`` over the floor markers in ``observations`` (id -> detection).

    Raises
    ------
    CalibrationError
        If ``observations`` is empty.
    """
    detector = detector or DetectorSettings()
    if not observations:
        raise CalibrationError("no floor markers to evaluate the camera pose against")
    ids = list(observations)
    obj = np.vstack([arena_marker(arena, i).corners_world() for i in ids])
    img = np.vstack([observations[i].corners_px for i in ids])
    proj = camera.project(pose, obj)
    d_px = np.linalg.norm(proj - img, axis=1)
    try:
        on_floor = intersect_rays_with_plane(
            pose, camera.undistort(img, detector.undistort_max_iterations, detector.undistort_eps_px), 0.0
        )
        d_mm = 1000.0 * np.linalg.norm(on_floor[:, :2] - obj[:, :2], axis=1)
    except GeometryError:
        d_mm = np.full(len(img), math.inf)
    per = tuple((i, float(np.sqrt(np.mean(d_px[4 * k : 4 * k + 4] ** 2)))) for k, i in enumerate(ids))
    per_max = tuple((i, float(d_px[4 * k : 4 * k + 4].max())) for k, i in enumerate(ids))
    return PoseErrors(
        rms_px=float(np.sqrt(np.mean(d_px**2))),
        max_px=float(d_px.max()),
        floor_rms_mm=float(np.sqrt(np.mean(d_mm**2))),
        floor_max_mm=float(d_mm.max()),
        per_marker_rms_px=per,
        per_marker_max_px=per_max,
    )


def arena_marker(arena: ArenaConfig, marker_id: int) -> Any:
    m = arena.floor_marker(marker_id)
    if m is None:
        raise KeyError(marker_id)
    return m


def _spread_m(arena: ArenaConfig, ids: Sequence[int]) -> float:
    """Smaller principal standard deviation of the marker centres, m (0 for fewer than 2 markers)."""
    if len(ids) < 2:
        return 0.0
    c = np.array([arena_marker(arena, i).center_m for i in ids])
    sv = np.linalg.svd(c - c.mean(axis=0), compute_uv=False)
    return float(sv[-1] / math.sqrt(len(ids))) if len(sv) == 2 else 0.0


def _check_enough(arena: ArenaConfig, ids: Sequence[int], dup: Sequence[int], s: CalibrationSettings) -> None:
    need = (
        f"needs >= {s.min_floor_markers} distinct floor markers not on one line "
        f"(spread >= {s.min_spread_m:g} m)"
    )
    if len(ids) < s.min_floor_markers:
        dup_note = f"; ids seen twice and not used: {list(dup)}" if dup else ""
        raise NotEnoughFloorMarkersError(
            f"camera pose {need}; saw {len(ids)} ({list(ids)}) of {sorted(arena.floor_ids)}{dup_note}"
        )
    spread = _spread_m(arena, ids)
    if spread < s.min_spread_m:
        raise NotEnoughFloorMarkersError(
            f"camera pose {need}; the {len(ids)} seen ({list(ids)}) are nearly on one line "
            f"(spread {spread:.3f} m)"
        )


def _solve(camera: CameraModel, arena: ArenaConfig, obs: Mapping[int, MarkerDetection]) -> CameraPose:
    ids = list(obs)
    obj = np.vstack([arena_marker(arena, i).corners_world() for i in ids]).astype(np.float64)
    img = np.vstack([obs[i].corners_px for i in ids]).astype(np.float64)
    k, d = camera.K, camera.dist
    n, rvecs, tvecs, errs = cv2.solvePnPGeneric(obj, img, k, d, flags=cv2.SOLVEPNP_IPPE)
    best: tuple[float, NDArray[np.float64], NDArray[np.float64]] | None = None
    for i in range(int(n)):
        rv, tv = np.asarray(rvecs[i], np.float64), np.asarray(tvecs[i], np.float64)
        r, _ = cv2.Rodrigues(rv)
        centre_z = float((-r.T @ tv.reshape(3))[2])
        err = float(np.ravel(errs)[i]) if errs is not None and len(np.ravel(errs)) > i else 0.0
        if centre_z > 0 and (best is None or err < best[0]):
            best = (err, rv, tv)
    if best is None:
        raise CalibrationError("solvePnP found no camera pose above the floor for the floor markers seen")
    rv_, tv_ = cv2.solvePnPRefineLM(obj, img, k, d, best[1].copy(), best[2].copy())
    rv, tv = np.asarray(rv_, np.float64).reshape(3, 1), np.asarray(tv_, np.float64).reshape(3, 1)
    return CameraPose(
        (float(rv[0, 0]), float(rv[1, 0]), float(rv[2, 0])),
        (float(tv[0, 0]), float(tv[1, 0]), float(tv[2, 0])),
    )


def solve_camera_pose(
    camera: CameraModel,
    arena: ArenaConfig,
    detections: Sequence[MarkerDetection],
    settings: CalibrationSettings | None = None,
    detector: DetectorSettings | None = None,
) -> CalibrationResult:
    """Solve the camera pose over the floor from the floor markers among ``detections``.

    Parameters
    ----------
    camera : CameraModel
    arena : ArenaConfig
    detections : sequence of MarkerDetection
        All markers of one frame (non-floor ids are ignored).
    settings : CalibrationSettings
        How many markers are needed, outlier and acceptance thresholds.
    detector : DetectorSettings
        Undistortion iterations (floor error in mm).

    Raises
    ------
    NotEnoughFloorMarkersError
        Fewer than ``settings.min_floor_markers`` usable floor markers, or all close to one line.
    CalibrationError
        No pose above the floor, or the RMS reprojection error exceeds ``max_reprojection_rms_px``.
    """
    settings = settings or CalibrationSettings()
    obs, dup = floor_observations(arena, detections)
    _check_enough(arena, list(obs), dup, settings)
    rejected = list(dup)
    while True:
        pose = _solve(camera, arena, obs)
        errors = evaluate_pose(camera, pose, arena, obs, detector)
        # each marker's worst ratio to the two outlier thresholds: a marker with one bad corner (a
        # dark seam or a missing white border next to it) can keep its RMS under the RMS threshold
        mx = dict(errors.per_marker_max_px)
        score = {
            i: max(rms / settings.outlier_marker_rms_px, mx[i] / settings.outlier_marker_max_px)
            for i, rms in errors.per_marker_rms_px
        }
        worst_id = max(score, key=lambda i: score[i])
        worst = score[worst_id]
        remaining = [i for i in obs if i != worst_id]
        if (
            worst > 1.0
            and len(remaining) >= settings.min_floor_markers
            and _spread_m(arena, remaining) >= settings.min_spread_m
        ):
            rejected.append(worst_id)
            obs = {i: obs[i] for i in remaining}
            continue
        break
    if errors.rms_px > settings.max_reprojection_rms_px:
        raise CalibrationError(
            f"camera pose rejected: RMS reprojection error {errors.rms_px:.2f} px over floor markers "
            f"{list(obs)} exceeds max_reprojection_rms_px = {settings.max_reprojection_rms_px:g} px"
        )
    return CalibrationResult(pose, errors, tuple(obs), tuple(sorted(rejected)))


def calibration_to_mapping(camera: CameraModel, result: CalibrationResult) -> dict[str, Any]:
    """The ``CAL.yaml`` mapping of a solve."""
    e = result.errors
    return {
        "camera_name": camera.name,
        "image_width": camera.width_px,
        "image_height": camera.height_px,
        "rvec": [round(float(x), 9) for x in result.pose.rvec],
        "tvec": [round(float(x), 9) for x in result.pose.tvec],
        "camera_center_m": [round(float(x), 6) for x in result.pose.center_world],
        "reprojection_rms_px": round(e.rms_px, 4),
        "reprojection_max_px": round(e.max_px, 4),
        "floor_rms_mm": round(e.floor_rms_mm, 3),
        "floor_max_mm": round(e.floor_max_mm, 3),
        "markers_used": [int(i) for i in result.markers_used],
        "markers_rejected": [int(i) for i in result.markers_rejected],
    }


def save_calibration(path: str | Path, camera: CameraModel, result: CalibrationResult) -> None:
    """Write ``CAL.yaml`` (format in the module docstring).

    Raises
    ------
    OutputError
        If the file cannot be written.
    """
    header = (
        "# Camera pose over the floor, world -> camera: X_c = R X_w + t (OpenCV solvePnP convention).\n"
        "# rvec: Rodrigues vector of R (rad); tvec: t (m). Written by overhead-calibrate.\n"
    )
    write_text(
        path,
        header
        + yaml.safe_dump(calibration_to_mapping(camera, result), sort_keys=False, default_flow_style=None),
    )


def camera_pose_from_mapping(
    data: Mapping[str, Any], camera: CameraModel | None = None, where: str = "CAL.yaml"
) -> CameraPose:
    """Validate a ``CAL.yaml`` mapping; with ``camera``, its image size must match.

    Raises
    ------
    ConfigError
        Missing ``rvec``/``tvec``, wrong lengths, NaN, unknown keys.
    ImageSizeError
        If the file's ``image_width`` x ``image_height`` differs from the camera calibration's.
    """
    check_keys(data, _CAL_KEYS, where, required=("rvec", "tvec"))
    rv = as_vector(data["rvec"], f"{where}: rvec", 3)
    tv = as_vector(data["tvec"], f"{where}: tvec", 3)
    if camera is not None and ("image_width" in data or "image_height" in data):
        w = as_int(data.get("image_width", camera.width_px), f"{where}: image_width", gt=0)
        h = as_int(data.get("image_height", camera.height_px), f"{where}: image_height", gt=0)
        if (w, h) != (camera.width_px, camera.height_px):
            raise ImageSizeError(
                f"{where}: camera pose was solved for {w}x{h} px images but the camera calibration "
                f"{camera.name!r} is for {camera.width_px}x{camera.height_px} px"
            )
    pose = CameraPose((rv[0], rv[1], rv[2]), (tv[0], tv[1], tv[2]))
    if not pose.center_world[2] > 0:
        raise ConfigError(f"{where}: rvec/tvec put the camera at or below the floor ({pose.center_world})")
    return pose


def load_camera_pose(path: str | Path, camera: CameraModel | None = None) -> CameraPose:
    """Read and validate ``CAL.yaml``."""
    return camera_pose_from_mapping(load_yaml(path), camera, str(path))
