"""The synthetic lab of the projector tests: the tracker's synthetic camera (true pose from
config/tracker/calibration_synthetic.yaml), its pose solved from the floor markers as
overhead-calibrate does, and a tilted, yawed pinhole projector above the floor (the truth)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from floor_projector.homography import FloorHomography, PatternSettings, pattern_image
from floor_projector.synthetic import PinholeProjector, camera_view_of_projection
from overhead_tracker.calibration import load_camera_pose, solve_camera_pose
from overhead_tracker.camera import CameraModel, CameraPose, load_camera
from overhead_tracker.config import RobotsConfig, load_arena
from overhead_tracker.detection import MarkerDetector
from overhead_tracker.render import SceneRenderer

REPO = Path(__file__).resolve().parents[2]
TRACKER = REPO / "config" / "tracker"


@dataclass
class Lab:
    camera: CameraModel
    true_camera_pose: CameraPose
    solved_camera_pose: CameraPose
    projector: PinholeProjector
    truth: FloorHomography
    pattern: PatternSettings
    frame: NDArray[np.uint8]  # the camera's view of the projected pattern
    renderer: SceneRenderer


def make_projector(width: int = 1920, height: int = 1080) -> PinholeProjector:
    pose = CameraPose.looking_down(
        [0.15, -0.1, 3.0], yaw_rad=math.radians(1.5), tilt_x_rad=math.radians(4), tilt_y_rad=math.radians(-3)
    )
    s = width / 1920
    return PinholeProjector(pose, width, height, 1000.0 * s, 955.0 * s, 560.0 * s)


def make_lab(seed: int = 1) -> Lab:
    camera = load_camera(TRACKER / "camera_synthetic.yaml")
    true_pose = load_camera_pose(TRACKER / "calibration_synthetic.yaml", camera)
    arena = load_arena(TRACKER / "arena.yaml")
    renderer = SceneRenderer(camera, true_pose, arena, RobotsConfig(()), seed=seed)
    floor = MarkerDetector(arena.dictionary).detect(renderer.render({}))
    solved = solve_camera_pose(camera, arena, floor).pose
    proj = make_projector()
    pattern = PatternSettings()
    h = proj.floor_to_projector()
    frame = camera_view_of_projection(
        camera, true_pose, h, pattern_image(pattern), renderer.background, seed=seed
    )
    return Lab(camera, true_pose, solved, proj, FloorHomography(h, 1920, 1080), pattern, frame, renderer)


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
