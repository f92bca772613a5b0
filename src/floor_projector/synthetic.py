"""What the overhead camera sees when the projector shows an image on the floor (numpy/OpenCV; tests
and benchmark).

:func:`camera_view_of_projection` renders by inverse mapping, exactly through both devices' models:
every camera sample (``supersample`` x ``supersample`` per pixel) is undistorted with the camera's
:class:`~overhead_tracker.camera.CameraModel`, its viewing ray is met with the floor (the camera's
:class:`~overhead_tracker.camera.CameraPose`), the floor point goes to the projector through the true
floor -> projector homography, and the projector image is sampled there (bilinear). The floor's
albedo (e.g. :attr:`overhead_tracker.render.SceneRenderer.background`, with its texture, boundary tape
and floor markers) is lit by ``ambient`` room light plus the projector; sensor noise is added last.

:class:`PinholeProjector` builds a true homography from a projector's pose and lens (the
homography of a pinhole device onto the plane ``z = 0``: ``K [r1 r2 t]``).

The synthetic lab of the tests and of ``scripts/bench_projector.py``: :func:`synthetic_lab`,
:func:`make_projector`, :func:`errors_against_truth` (a homography against the true one over the lit
arena).

Entry points: :func:`camera_view_of_projection`, :class:`PinholeProjector`, :func:`synthetic_lab`,
:func:`errors_against_truth`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from overhead_tracker.calibration import load_camera_pose, solve_camera_pose
from overhead_tracker.camera import CameraModel, CameraPose, intersect_rays_with_plane, load_camera
from overhead_tracker.config import RobotsConfig, load_arena
from overhead_tracker.detection import MarkerDetector
from overhead_tracker.render import SceneRenderer

from .homography import FloorHomography, PatternSettings, pattern_image

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PinholeProjector:
    """A projector as a pinhole device: pose over the floor (``CameraPose`` convention, world -> device)
    and focal length / principal point in pixels of a ``width_px`` x ``height_px`` image."""

    pose: CameraPose
    width_px: int
    height_px: int
    focal_px: float
    cx_px: float
    cy_px: float

    @property
    def K(self) -> FloatArray:
        return np.array([[self.focal_px, 0.0, self.cx_px], [0.0, self.focal_px, self.cy_px], [0.0, 0.0, 1.0]])

    def floor_to_projector(self) -> FloatArray:
        """The true homography floor (x, y, m) -> projector pixels, (3, 3)."""
        r, t = self.pose.rotation, self.pose.translation
        h = self.K @ np.column_stack([r[:, 0], r[:, 1], t])
        return np.asarray(h / h[2, 2])


def _camera_floor_map(camera: CameraModel, pose: CameraPose, step_px: int) -> tuple[FloatArray, FloatArray]:
    """Floor x and y (m) of camera pixels on a grid every ``step_px`` (pixel centres), grids (Hc, Wc)."""
    us = np.arange(0, camera.width_px + step_px, step_px, dtype=np.float64)
    vs = np.arange(0, camera.height_px + step_px, step_px, dtype=np.float64)
    uu, vv = np.meshgrid(us, vs)
    px = np.column_stack([uu.ravel(), vv.ravel()])
    xyz = intersect_rays_with_plane(pose, camera.undistort(px), 0.0)
    return xyz[:, 0].reshape(uu.shape), xyz[:, 1].reshape(uu.shape)


def camera_view_of_projection(
    camera: CameraModel,
    camera_pose: CameraPose,
    floor_to_projector: FloatArray,
    projector_image: NDArray[np.uint8],
    albedo: NDArray[np.float32],
    ambient: float = 0.3,
    gain: float = 1.5,
    supersample: int = 2,
    projector_blur_px: float = 0.7,
    noise_dn: float = 2.0,
    seed: int = 0,
    map_step_px: int = 4,
) -> NDArray[np.uint8]:
    """A camera frame (uint8 grey, camera size) of the floor lit by the projector showing an image.

    Parameters
    ----------
    camera, camera_pose : CameraModel, CameraPose
        The camera's true intrinsics and pose.
    floor_to_projector : ndarray, shape (3, 3)
        The true homography.
    projector_image : ndarray, shape (Hp, Wp), uint8
        What the projector shows (0 black, 255 full white).
    albedo : ndarray, shape (H, W), float32 DN
        The floor as the camera sees it under full light (e.g. ``SceneRenderer.background``).
    ambient : float
        Room light as a fraction of full light (where the projector is black).
    gain : float
        Camera exposure: the albedo is scaled by this under full light (clipped at 255 DN).
    supersample : int
        Samples per camera pixel along each axis (area-averaged).
    projector_blur_px : float
        Gaussian defocus of the projector, sigma in projector pixels (0: sharp).
    noise_dn : float
        Sensor noise (std), DN.
    seed : int
    map_step_px : int
        The floor map is computed exactly every this many camera pixels and interpolated (bicubic) in
        between (the mapping is smooth: the interpolation error is far below a thousandth of a pixel).
    """
    h, w = camera.height_px, camera.width_px
    fx, fy = _camera_floor_map(camera, camera_pose, map_step_px)
    hm = np.asarray(floor_to_projector, dtype=np.float64)
    q = np.stack([fx, fy, np.ones_like(fx)], axis=-1) @ hm.T
    pu = (q[..., 0] / q[..., 2]).astype(np.float32)
    pv = (q[..., 1] / q[..., 2]).astype(np.float32)
    ss = int(supersample)
    # fine samples: camera coordinate u = (i + 0.5) / ss - 0.5, in coarse-grid units u / step
    fu = ((np.arange(w * ss, dtype=np.float64) + 0.5) / ss - 0.5) / map_step_px
    fv = ((np.arange(h * ss, dtype=np.float64) + 0.5) / ss - 0.5) / map_step_px
    gu, gv = np.meshgrid(fu.astype(np.float32), fv.astype(np.float32))
    map_u = cv2.remap(pu, gu, gv, cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE)
    map_v = cv2.remap(pv, gu, gv, cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE)
    src = np.asarray(projector_image, dtype=np.float32) / np.float32(255.0)
    if projector_blur_px > 0:
        src = np.asarray(cv2.GaussianBlur(src, (0, 0), projector_blur_px), dtype=np.float32)
    light = cv2.remap(src, map_u, map_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=(0.0,))
    if ss > 1:
        light = cv2.resize(light, (w, h), interpolation=cv2.INTER_AREA)
    img = (
        albedo.astype(np.float32)
        * np.float32(gain)
        * (np.float32(ambient) + np.float32(1.0 - ambient) * light)
    )
    if noise_dn > 0:
        img += np.random.default_rng(seed).standard_normal(img.shape, dtype=np.float32) * np.float32(noise_dn)
    return np.asarray(np.clip(img + 0.5, 0, 255).astype(np.uint8))


@dataclass
class SyntheticLab:
    """The synthetic lab of :func:`synthetic_lab` (``frame``: the camera's view of the pattern)."""

    camera: CameraModel
    true_camera_pose: CameraPose
    solved_camera_pose: CameraPose
    projector: PinholeProjector
    truth: FloorHomography
    pattern: PatternSettings
    frame: NDArray[np.uint8]  # the camera's view of the projected pattern
    renderer: SceneRenderer


def make_projector(width: int = 1920, height: int = 1080) -> PinholeProjector:
    """A projector 3 m above the floor, yawed 1.5 deg and tilted 4 and -3 deg, lighting about
    5.8 m x 3.2 m of the arena (1920 x 1080 px; other sizes scale the lens)."""
    pose = CameraPose.looking_down(
        [0.15, -0.1, 3.0], yaw_rad=math.radians(1.5), tilt_x_rad=math.radians(4), tilt_y_rad=math.radians(-3)
    )
    s = width / 1920
    return PinholeProjector(pose, width, height, 1000.0 * s, 955.0 * s, 560.0 * s)


def synthetic_lab(config_dir: Path, seed: int = 1) -> SyntheticLab:
    """The tracker's synthetic camera of ``config_dir`` (``camera_synthetic.yaml``, true pose
    ``calibration_synthetic.yaml``, ``arena.yaml``), its pose solved from the floor markers as
    ``overhead-calibrate`` does, the projector of :func:`make_projector` showing the default pattern,
    and the camera's frame of it."""
    camera = load_camera(config_dir / "camera_synthetic.yaml")
    true_pose = load_camera_pose(config_dir / "calibration_synthetic.yaml", camera)
    arena = load_arena(config_dir / "arena.yaml")
    renderer = SceneRenderer(camera, true_pose, arena, RobotsConfig(()), seed=seed)
    floor = MarkerDetector(arena.dictionary).detect(renderer.render({}))
    solved = solve_camera_pose(camera, arena, floor).pose
    proj = make_projector()
    pattern = PatternSettings()
    h = proj.floor_to_projector()
    frame = camera_view_of_projection(
        camera, true_pose, h, pattern_image(pattern), renderer.background, seed=seed
    )
    return SyntheticLab(
        camera, true_pose, solved, proj, FloorHomography(h, 1920, 1080), pattern, frame, renderer
    )


def errors_against_truth(est: FloorHomography, truth: FloorHomography) -> dict[str, float]:
    """Errors of ``est`` over the lit part of the 7 m x 3 m arena (every 5 cm): projector px (where a
    floor point is drawn) and floor mm (where a projector pixel lands)."""
    xs, ys = np.meshgrid(np.arange(-3.5, 3.5001, 0.05), np.arange(-1.5, 1.5001, 0.05))
    p = np.column_stack([xs.ravel(), ys.ravel()])
    ut, _ = truth.to_projector(p)
    lit = (ut[:, 0] >= 0) & (ut[:, 0] < truth.width_px) & (ut[:, 1] >= 0) & (ut[:, 1] < truth.height_px)
    ue, _ = est.to_projector(p[lit])
    d_px = np.linalg.norm(ue - ut[lit], axis=1)
    d_mm = 1000.0 * np.linalg.norm(est.to_floor(ut[lit]) - p[lit], axis=1)
    return {
        "points": int(lit.sum()),
        "px_rms": float(np.sqrt(np.mean(d_px**2))),
        "px_max": float(d_px.max()),
        "mm_rms": float(np.sqrt(np.mean(d_mm**2))),
        "mm_max": float(d_mm.max()),
    }
