"""Pure geometry and camera-model helpers: numbers in, numbers out, no ROS, no images."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tracker_testlib import Setup

from overhead_tracker.camera import CameraModel, CameraPose, intersect_rays_with_plane, rotation_looking_down
from overhead_tracker.config import marker_corners_local
from overhead_tracker.exceptions import GeometryError
from overhead_tracker.geometry import (
    angle_difference,
    apply_homography,
    fit_square,
    pose_to_marker_corners,
    wrap_angle,
)
from overhead_tracker.tracker import locate_marker

angles = st.floats(-10.0, 10.0, allow_nan=False)


@given(angles)
def test_wrap_angle_range_and_equivalence(a: float) -> None:
    w = float(wrap_angle(a))
    assert -math.pi < w <= math.pi
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9)
    assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-9)


def test_angle_difference_wraps() -> None:
    assert float(angle_difference(math.pi - 0.1, -math.pi + 0.1)) == pytest.approx(-0.2)
    assert float(wrap_angle(-math.pi)) == pytest.approx(math.pi)


def test_marker_corner_order_and_frame() -> None:
    c = marker_corners_local(0.2)
    # Top-left, top-right, bottom-right, bottom-left, with x to the right and y up (z up).
    np.testing.assert_allclose(c, [[-0.1, 0.1], [0.1, 0.1], [0.1, -0.1], [-0.1, -0.1]])
    left_mid, right_mid = c[[0, 3]].mean(axis=0), c[[1, 2]].mean(axis=0)
    np.testing.assert_allclose(right_mid - left_mid, [0.2, 0.0])


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-3, 3),
    st.floats(-1.5, 1.5),
    st.floats(-math.pi, math.pi),
    st.floats(0.02, 0.3),
)
def test_fit_square_recovers_pose_exactly(x: float, y: float, th: float, size: float) -> None:
    corners = pose_to_marker_corners(x, y, th, size, 0.1)[:, :2]
    fit = fit_square(corners, size)
    assert fit.center == pytest.approx([x, y], abs=1e-12)
    assert float(angle_difference(fit.theta_rad, th)) == pytest.approx(0.0, abs=1e-9)
    assert fit.scale == pytest.approx(1.0)
    assert fit.residual_m == pytest.approx(0.0, abs=1e-12)
    # For exact corners the fit's heading is the left-edge -> right-edge direction.
    d = corners[[1, 2]].mean(axis=0) - corners[[0, 3]].mean(axis=0)
    assert float(angle_difference(math.atan2(d[1], d[0]), fit.theta_rad)) == pytest.approx(0.0, abs=1e-9)


def test_fit_square_reports_scale_and_residual() -> None:
    corners = pose_to_marker_corners(0, 0, 0.3, 0.12, 0)[:, :2]
    fit = fit_square(corners, 0.10)
    assert fit.scale == pytest.approx(1.2)
    assert fit.residual_m == pytest.approx(0.01 * math.sqrt(2), rel=1e-6)


def test_apply_homography() -> None:
    h = np.array([[2.0, 0, 1], [0, 3, -1], [0, 0, 1]])
    np.testing.assert_allclose(apply_homography(h, [[1, 1], [0, 0]]), [[3, 2], [1, -1]])


def test_camera_looking_down_shows_the_floor_as_a_map() -> None:
    r = rotation_looking_down()
    np.testing.assert_allclose(r, np.diag([1.0, -1.0, -1.0]))
    cam = CameraModel("t", 200, 100, (100, 0, 99.5, 0, 100, 49.5, 0, 0, 1), "plumb_bob", (0, 0, 0, 0, 0))
    pose = CameraPose.looking_down([0, 0, 2.0])
    uv = cam.project(pose, [[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    assert uv[0] == pytest.approx([99.5, 49.5])
    assert uv[1][0] > uv[0][0]  # world x to the right
    assert uv[2][1] < uv[0][1]  # world y up in the image
    np.testing.assert_allclose(pose.center_world, [0, 0, 2.0], atol=1e-12)


def test_intersect_rays_with_plane() -> None:
    pose = CameraPose.looking_down([0.5, -0.2, 3.0], yaw_rad=0.3, tilt_x_rad=0.05)
    cam = CameraModel("t", 640, 480, (500, 0, 319.5, 0, 500, 239.5, 0, 0, 1), "plumb_bob", (0.0,) * 5)
    pts = np.array([[1.0, 0.5, 0.1], [-0.7, 0.2, 0.1]])
    n = cam.undistort(cam.project(pose, pts))
    np.testing.assert_allclose(intersect_rays_with_plane(pose, n, 0.1), pts, atol=1e-9)
    # The same rays meet the floor further out: the error of ignoring the height.
    on_floor = intersect_rays_with_plane(pose, n, 0.0)
    c = pose.center_world
    for p, f in zip(pts, on_floor, strict=True):
        assert np.linalg.norm(f[:2] - c[:2]) == pytest.approx(
            np.linalg.norm(p[:2] - c[:2]) * c[2] / (c[2] - 0.1)
        )
    with pytest.raises(GeometryError, match="behind the camera"):
        intersect_rays_with_plane(pose, n, 5.0)


def test_distortion_round_trip_to_the_frame_corners(full: Setup) -> None:
    cam = full.camera
    px = np.array(
        [[0.0, 0.0], [1919.0, 0.0], [1919.0, 1079.0], [0.0, 1079.0], [960.0, 540.0], [100.0, 900.0]]
    )
    n = cam.undistort(px)
    pose = CameraPose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    back = cam.project(pose, np.column_stack([n, np.ones(len(n))]))
    np.testing.assert_allclose(back, px, atol=1e-4)


def test_scaled_camera_keeps_the_lens(full: Setup) -> None:
    cam = full.camera
    pose = full.pose
    half = cam.scaled(0.5)
    assert (half.width_px, half.height_px) == (960, 540)
    pts = np.array([[2.9, 1.4, 0.1], [-2.0, -1.0, 0.0], [0.0, 0.0, 0.1]])
    np.testing.assert_allclose(half.project(pose, pts) + 0.5, 0.5 * (cam.project(pose, pts) + 0.5), atol=1e-9)


def test_locate_marker_on_exact_corners_at_height(full: Setup) -> None:
    cam, pose = full.camera, full.pose
    for x, y, th in [(2.95, 1.45, 0.4), (-2.95, -1.45, -2.8), (0.0, 0.0, math.pi)]:
        px = cam.project(pose, pose_to_marker_corners(x, y, th, 0.08, 0.10))
        fit = locate_marker(cam, pose, px, 0.08, 0.10)
        assert fit.center == pytest.approx([x, y], abs=1e-7)
        assert float(angle_difference(fit.theta_rad, th)) == pytest.approx(0.0, abs=1e-6)
