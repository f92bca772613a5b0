"""The synthetic renderer: where it draws, determinism, and the image effects."""

from __future__ import annotations

import math

import numpy as np
from tracker_testlib import Setup

from overhead_tracker.detection import MarkerDetector
from overhead_tracker.geometry import pose_to_marker_corners
from overhead_tracker.render import RobotState, SceneRenderer, linear_blur_kernel
from overhead_tracker.settings import ImageEffects, RenderSettings


def test_rendered_corners_are_where_the_camera_model_puts_them(
    full: Setup, full_renderer: SceneRenderer
) -> None:
    poses = {"jetbot1": (2.9, -1.4, 0.7), "jetbot2": (-0.4, 0.3, -2.2)}
    dets = {d.marker_id: d for d in MarkerDetector(full.arena.dictionary).detect(full_renderer.render(poses))}
    assert set(dets) == set(full.arena.floor_ids) | {1, 2}
    for rid, (x, y, th) in poses.items():
        r = full.robots.robot(rid)
        truth = full.camera.project(
            full.pose, pose_to_marker_corners(x, y, th, r.marker_size_m, r.marker_height_m)
        )
        # Sub-pixel detection on the anti-aliased rendering: corners within 0.4 px, centre within 0.1 px.
        assert np.abs(dets[r.marker_id].corners_px - truth).max() < 0.4
        assert np.linalg.norm(dets[r.marker_id].center_px - truth.mean(axis=0)) < 0.1


def test_renderer_is_deterministic_per_seed(small: Setup) -> None:
    effects = ImageEffects(noise_sigma_dn=3.0, gain_jitter=0.1, motion_blur_px=2.0)
    poses = {"jetbot1": (0.0, 0.0, 0.0)}
    a = SceneRenderer(small.camera, small.pose, small.arena, small.robots, seed=7).render(poses, effects)
    b = SceneRenderer(small.camera, small.pose, small.arena, small.robots, seed=7).render(poses, effects)
    c = SceneRenderer(small.camera, small.pose, small.arena, small.robots, seed=8).render(poses, effects)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a.astype(int) - c.astype(int)).mean() > 1.0


def test_lighting_and_noise(small: Setup) -> None:
    flat = RenderSettings(floor_texture_dn=0.0, outline_width_m=0.0)
    r = SceneRenderer(
        small.camera, small.pose, small.arena.with_floor_markers(set()), small.robots, flat, seed=1
    )
    base = r.render({}).astype(float)
    assert base.std() < 0.6 and abs(base.mean() - flat.floor_gray) < 0.6
    noisy = r.render({}, ImageEffects(noise_sigma_dn=5.0)).astype(float)
    assert abs(noisy.std() - 5.0) < 0.3
    bright = r.render({}, ImageEffects(gain=1.5, offset_dn=10.0)).astype(float)
    assert abs(bright.mean() - (1.5 * flat.floor_gray + 10.0)) < 0.6
    grad = r.render({}, ImageEffects(gradient_x=0.4)).astype(float)
    left, right = grad[:, :50].mean(), grad[:, -50:].mean()
    assert right / left > 1.3


def test_blur_kernel_is_normalised_and_centred() -> None:
    for length, angle in ((3.0, 0.0), (5.5, 0.7), (1.0, math.pi / 2)):
        k = linear_blur_kernel(length, angle)
        assert abs(float(k.sum()) - 1.0) < 1e-6
        ys, xs = np.mgrid[: k.shape[0], : k.shape[1]]
        c = (k.shape[0] - 1) / 2
        assert abs(float((k * xs).sum()) - c) < 1e-6 and abs(float((k * ys).sum()) - c) < 1e-6
        spread = math.sqrt(float((k * ((xs - c) ** 2 + (ys - c) ** 2)).sum()))
        assert abs(spread - length / math.sqrt(12)) < 0.25  # a uniform segment of that length


def test_motion_blur_smears_a_moving_robot_only(small: Setup) -> None:
    r = SceneRenderer(small.camera, small.pose, small.arena, small.robots, seed=1)
    still = {"jetbot1": RobotState(0.0, 0.0, 0.0), "jetbot2": RobotState(1.5, 0.0, 0.0)}
    moving = {"jetbot1": RobotState(0.0, 0.0, 0.0, 2.0, 0.0, 0.0), "jetbot2": RobotState(1.5, 0.0, 0.0)}
    e = ImageEffects(exposure_s=0.03)
    a, b = r.render(still, e).astype(float), r.render(moving, e).astype(float)

    def sharpness(img: np.ndarray, x: float) -> float:
        u, v = small.camera.project(small.pose, [[x, 0.0, 0.1]])[0].round().astype(int)
        patch = img[v - 12 : v + 12, u - 12 : u + 12]
        return float(np.abs(np.diff(patch, axis=1)).mean())

    assert sharpness(b, 0.0) < 0.8 * sharpness(a, 0.0)
    assert abs(sharpness(b, 1.5) - sharpness(a, 1.5)) < 1e-9
