"""Known-geometry tests of the tracker on rendered frames."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from tracker_testlib import Setup

from overhead_tracker.baseline import floor_homography, homography_robot_positions
from overhead_tracker.calibration import solve_camera_pose
from overhead_tracker.detection import MarkerDetector, merge_windows, to_gray
from overhead_tracker.exceptions import ImageError, ImageSizeError
from overhead_tracker.geometry import angle_difference
from overhead_tracker.render import MarkerPlacement, RobotState, SceneRenderer
from overhead_tracker.settings import ImageEffects, TrackerSettings
from overhead_tracker.tracker import CameraPosePolicy, MissingReason, PoseSource, SearchMode, Tracker

#: Robots at the four corners of the 6 m x 3 m robot area (markers fully inside).
EDGE_POSES = {
    "jetbot1": (2.94, 1.44, 0.3),
    "jetbot2": (-2.94, 1.44, 2.0),
    "jetbot3": (-2.94, -1.44, -2.5),
    "jetbot4": (2.94, -1.44, -0.7),
}


def _err_mm(p: object, truth: tuple[float, float, float]) -> float:
    return 1000.0 * math.hypot(p.x_m - truth[0], p.y_m - truth[1])  # type: ignore[attr-defined]


def test_marker_height_matters_at_the_arena_edges(full: Setup, full_renderer: SceneRenderer) -> None:
    img = full_renderer.render(EDGE_POSES)
    dets = MarkerDetector(full.arena.dictionary).detect(img)
    cal = solve_camera_pose(full.camera, full.arena, dets)
    result = Tracker(full.camera, full.arena, full.robots, cal.pose).process(img)
    h = floor_homography(full.camera, full.arena, dets)
    naive = homography_robot_positions(full.camera, h, full.robots, dets)
    assert set(result.poses) == set(EDGE_POSES)
    for rid, truth in EDGE_POSES.items():
        ours = _err_mm(result.poses[rid], truth)
        floor_plane = 1000.0 * math.hypot(naive[rid][0] - truth[0], naive[rid][1] - truth[1])
        # 3.3 m out under a 3.2 m camera, a 10 cm high marker lands ~10 cm too far out on the floor plane.
        assert floor_plane > 70.0, (rid, floor_plane)
        assert ours < 2.0, (rid, ours)
        assert float(angle_difference(result.poses[rid].theta_rad, truth[2])) == pytest.approx(
            0.0, abs=math.radians(1.5)
        )


def test_positions_across_the_arena(full: Setup, full_renderer: SceneRenderer) -> None:
    rng = np.random.default_rng(11)
    tracker = Tracker(full.camera, full.arena, full.robots, full.pose)
    errs = []
    for _ in range(3):
        xs = rng.permutation(np.linspace(-2.8, 2.8, 4))
        poses = {
            f"jetbot{i + 1}": (float(xs[i]), float(rng.uniform(-1.4, 1.4)), float(rng.uniform(-3, 3)))
            for i in range(4)
        }
        result = tracker.process(full_renderer.render(poses))
        assert not result.missing
        errs += [_err_mm(result.poses[r], t) for r, t in poses.items()]
    assert max(errs) < 2.0
    assert float(np.median(errs)) < 1.0


def test_heading_over_the_full_circle(full: Setup, full_renderer: SceneRenderer) -> None:
    headings = np.linspace(-math.pi, math.pi, 24, endpoint=False)
    spots = [(-1.5, 0.6), (1.5, 0.6), (-1.5, -0.6), (1.5, -0.6)]
    tracker = Tracker(
        full.camera, full.arena, full.robots, full.pose, tracker=TrackerSettings(roi_tracking=False)
    )
    errors = []
    for k in range(0, len(headings), 4):
        poses = {f"jetbot{i + 1}": (*spots[i], float(headings[k + i])) for i in range(4)}
        result = tracker.process(full_renderer.render(poses))
        for rid, (_, _, th) in poses.items():
            errors.append(abs(math.degrees(float(angle_difference(result.poses[rid].theta_rad, th)))))
    # No quarter-turn or half-turn ambiguity anywhere on the circle, and sub-degree accuracy.
    assert max(errors) < 1.5
    assert float(np.mean(errors)) < 0.6


def test_missing_marker_is_reported_and_never_guessed(full: Setup, full_renderer: SceneRenderer) -> None:
    tracker = Tracker(full.camera, full.arena, full.robots, full.pose)
    poses = {"jetbot1": (0.5, 0.2, 0.0), "jetbot2": (-1.0, -0.5, 1.0), "jetbot4": (2.0, 1.0, -1.0)}
    result = tracker.process(full_renderer.render(poses))
    assert set(result.poses) == {"jetbot1", "jetbot2", "jetbot4"}
    assert result.missing == {"jetbot3": MissingReason.NOT_SEEN}


def test_duplicated_marker_id_reports_the_robot_missing(full: Setup, full_renderer: SceneRenderer) -> None:
    tracker = Tracker(full.camera, full.arena, full.robots, full.pose)
    poses = {"jetbot1": (0.5, 0.2, 0.0), "jetbot2": (-1.0, -0.5, 1.0)}
    twin = MarkerPlacement(2, 1.8, -1.0, 0.5, 0.08, 0.10)  # a second marker with jetbot2's id
    result = tracker.process(full_renderer.render(poses, extra_markers=[twin]))
    assert result.missing["jetbot2"] is MissingReason.DUPLICATE_MARKER
    assert "jetbot2" not in result.poses
    assert _err_mm(result.poses["jetbot1"], poses["jetbot1"]) < 2.0


def test_marker_of_the_wrong_size_is_rejected(full: Setup, full_renderer: SceneRenderer) -> None:
    tracker = Tracker(full.camera, full.arena, full.robots, full.pose)
    big = MarkerPlacement(3, 0.0, 0.0, 0.0, 0.12, 0.10)  # jetbot3's id printed 50 % too large
    result = tracker.process(full_renderer.render({}, extra_markers=[big]))
    assert result.missing["jetbot3"] is MissingReason.SIZE_MISMATCH


def test_unknown_marker_ids_are_listed(full: Setup, full_renderer: SceneRenderer) -> None:
    tracker = Tracker(full.camera, full.arena, full.robots, full.pose)
    result = tracker.process(
        full_renderer.render({}, extra_markers=[MarkerPlacement(17, 0.0, 0.0, 0.0, 0.08, 0.1)])
    )
    assert result.unknown_ids == (17,)
    assert set(result.missing) == set(full.robots.ids)


def test_frames_of_the_wrong_size_or_type(full: Setup) -> None:
    tracker = Tracker(full.camera, full.arena, full.robots, full.pose)
    with pytest.raises(ImageSizeError, match="960x540"):
        tracker.process(np.zeros((540, 960), np.uint8))
    with pytest.raises(ImageError, match="uint8"):
        tracker.process(np.zeros((1080, 1920), np.float32))
    with pytest.raises(ImageError, match="shape"):
        to_gray(np.zeros((1080, 1920, 2), np.uint8))


def test_window_tracking_follows_moving_robots_and_drops_lost_ones(
    small: Setup, small_renderer: SceneRenderer
) -> None:
    settings = TrackerSettings(full_search_period_frames=50, lost_search_period_frames=3)
    two = small.robots.subset(["jetbot1", "jetbot2"])
    tracker = Tracker(small.camera, small.arena, two, small.pose, tracker=settings)
    searches = []
    for k in range(12):
        poses = {
            "jetbot1": RobotState(-2.0 + 0.03 * k, 0.5, 0.1 * k),
            "jetbot2": RobotState(1.0, -0.8 + 0.02 * k, -0.05 * k),
        }
        if k >= 6:
            poses.pop("jetbot2")  # jetbot2 leaves the view
        result = tracker.process(small_renderer.render(poses))
        searches.append(result.search)
        for rid, t in poses.items():
            assert _err_mm(result.poses[rid], (t.x_m, t.y_m, t.theta_rad)) < 4.0
        if k >= 6:
            assert "jetbot2" not in result.poses  # never a stale pose
            assert result.missing["jetbot2"] is MissingReason.NOT_SEEN
    assert searches[0] is SearchMode.FULL
    assert searches[1:6].count(SearchMode.WINDOWS) == 5
    # Frame 6: jetbot2 lost from its window -> whole-frame search at once; then at most every 3rd frame.
    assert searches[6] is SearchMode.FULL
    assert searches[7:].count(SearchMode.FULL) <= 2


def test_merge_windows_never_leaves_overlaps() -> None:
    merged = merge_windows([(0, 0, 10, 10), (5, 5, 20, 20), (30, 30, 40, 40), (18, 0, 25, 3)])
    assert (30, 30, 40, 40) in merged and len(merged) == 2
    for i, a in enumerate(merged):
        for b in merged[i + 1 :]:
            assert a[2] < b[0] or b[2] < a[0] or a[3] < b[1] or b[3] < a[1]


def test_camera_pose_policies(small: Setup, small_renderer: SceneRenderer) -> None:
    poses = {"jetbot1": (0.3, 0.3, 0.0)}
    img = small_renderer.render(poses)
    sparse = SceneRenderer(
        small.camera, small.pose, small.arena.with_floor_markers({40, 41}), small.robots, seed=4
    )
    img_sparse = sparse.render(poses)

    each = Tracker(small.camera, small.arena, small.robots, None, CameraPosePolicy.EACH_FRAME)
    r1 = each.process(img)
    assert r1.pose_source is PoseSource.THIS_FRAME and "jetbot1" in r1.poses
    assert r1.floor_errors is not None and r1.floor_errors.rms_px < 0.5
    r2 = each.process(img_sparse)  # two floor markers: not enough, and no reuse
    assert r2.pose_source is PoseSource.NONE and r2.missing["jetbot1"] is MissingReason.NO_CAMERA_POSE
    assert r2.calibration_message is not None and "needs >= 3" in r2.calibration_message

    keep = Tracker(small.camera, small.arena, small.robots, None, CameraPosePolicy.KEEP_LAST)
    keep.process(img)
    keep.reset()  # force a whole-frame search on the sparse frame
    r3 = keep.process(img_sparse)
    assert r3.pose_source is PoseSource.PREVIOUS and "jetbot1" in r3.poses
    assert _err_mm(r3.poses["jetbot1"], poses["jetbot1"]) < 4.0


def test_tracking_survives_blur_noise_and_lighting(small: Setup, small_renderer: SceneRenderer) -> None:
    effects = ImageEffects(
        exposure_s=0.02,
        motion_blur_px=1.0,
        noise_sigma_dn=4.0,
        gradient_x=0.3,
        gain_jitter=0.15,
        offset_jitter_dn=10,
    )
    tracker = Tracker(
        small.camera,
        small.arena,
        small.robots,
        small.pose,
        tracker=replace(TrackerSettings(), roi_tracking=False),
    )
    found = 0
    for k in range(4):
        poses = {
            f"jetbot{i + 1}": RobotState(-2.4 + 1.6 * i, 0.9 - 0.6 * k, 0.7 * k + i, 0.3, -0.2, 1.0)
            for i in range(4)
        }
        result = tracker.process(small_renderer.render(poses, effects))
        for rid, t in poses.items():
            if rid in result.poses:
                found += 1
                assert _err_mm(result.poses[rid], (t.x_m, t.y_m, t.theta_rad)) < 8.0
    assert found >= 15
