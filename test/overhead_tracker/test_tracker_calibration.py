"""Camera pose from the floor markers, and the ``overhead-calibrate`` CLI."""

from __future__ import annotations

import subprocess
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from tracker_testlib import VENV_BIN, Setup

from overhead_tracker.calibration import load_camera_pose, solve_camera_pose
from overhead_tracker.cli import calibrate
from overhead_tracker.config import ArenaConfig
from overhead_tracker.detection import MarkerDetector
from overhead_tracker.exceptions import NotEnoughFloorMarkersError
from overhead_tracker.render import SceneRenderer
from overhead_tracker.settings import CalibrationSettings


def _detect(setup: Setup, img: np.ndarray) -> list:
    return MarkerDetector(setup.arena.dictionary).detect(img)


def test_solve_recovers_the_true_camera_pose(full: Setup, full_renderer: SceneRenderer) -> None:
    img = full_renderer.render({"jetbot1": (0.0, 0.0, 0.0)})
    res = solve_camera_pose(full.camera, full.arena, _detect(full, img))
    assert res.markers_used == tuple(sorted(full.arena.floor_ids))
    assert np.linalg.norm(res.pose.center_world - full.pose.center_world) < 0.003  # m
    angle = np.degrees(
        np.arccos(np.clip((np.trace(res.pose.rotation.T @ full.pose.rotation) - 1) / 2, -1, 1))
    )
    assert angle < 0.05  # deg
    assert res.errors.rms_px < 0.4 and res.errors.floor_rms_mm < 1.5


def _arena_ids(arena: ArenaConfig, ids: set[int]) -> ArenaConfig:
    return arena.with_floor_markers(ids)


def test_too_few_floor_markers_are_refused_with_the_documented_message(small: Setup) -> None:
    two = SceneRenderer(small.camera, small.pose, _arena_ids(small.arena, {40, 42}), small.robots, seed=1)
    with pytest.raises(NotEnoughFloorMarkersError) as ei:
        solve_camera_pose(small.camera, small.arena, _detect(small, two.render({})))
    msg = str(ei.value)
    assert "needs >= 3 distinct floor markers not on one line" in msg and "saw 2 ([40, 42])" in msg
    line = SceneRenderer(
        small.camera, small.pose, _arena_ids(small.arena, {40, 43, 44}), small.robots, seed=1
    )
    with pytest.raises(NotEnoughFloorMarkersError, match="nearly on one line"):
        solve_camera_pose(small.camera, small.arena, _detect(small, line.render({})))
    # The threshold is a setting: one marker may be allowed explicitly.
    one = SceneRenderer(small.camera, small.pose, _arena_ids(small.arena, {46}), small.robots, seed=1)
    lenient = CalibrationSettings(min_floor_markers=1, min_spread_m=0.0)
    res = solve_camera_pose(small.camera, small.arena, _detect(small, one.render({})), lenient)
    assert res.markers_used == (46,)


def test_a_moved_floor_marker_is_rejected_as_an_outlier(small: Setup) -> None:
    moved = tuple(
        replace(m, center_m=(m.center_m[0] - 0.06, m.center_m[1])) if m.marker_id == 45 else m
        for m in small.arena.floor_markers
    )
    r = SceneRenderer(
        small.camera, small.pose, replace(small.arena, floor_markers=moved), small.robots, seed=1
    )
    res = solve_camera_pose(small.camera, small.arena, _detect(small, r.render({})))
    assert res.markers_rejected == (45,)
    assert np.linalg.norm(res.pose.center_world - small.pose.center_world) < 0.01


def test_a_floor_marker_with_one_bad_corner_is_rejected_though_its_rms_is_small(small: Setup) -> None:
    dets = _detect(
        small, SceneRenderer(small.camera, small.pose, small.arena, small.robots, seed=1).render({})
    )
    k = next(j for j, d in enumerate(dets) if d.marker_id == 45)
    corners = dets[k].corners_px.copy()
    corners[2] += (3.7 / np.sqrt(2), 3.7 / np.sqrt(2))  # one corner 3.7 px off, as by a dark seam
    dets[k] = replace(dets[k], corners_px=corners)
    strict_rms_only = CalibrationSettings(outlier_marker_max_px=1e9)
    kept = solve_camera_pose(small.camera, small.arena, dets, strict_rms_only)
    assert kept.markers_rejected == ()  # its RMS (about 1.85 px) passes the 2 px RMS rule
    assert 1.5 < dict(kept.errors.per_marker_rms_px)[45] < 2.0
    res = solve_camera_pose(small.camera, small.arena, dets)
    assert res.markers_rejected == (45,)
    assert res.errors.max_px < 1.0
    assert np.linalg.norm(res.pose.center_world - small.pose.center_world) < 0.003


def test_calibrate_cli_writes_the_pose_and_an_overlay(
    full: Setup, full_renderer: SceneRenderer, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    image = tmp_path / "floor.png"
    cv2.imwrite(str(image), full_renderer.render({}))
    out, overlay = tmp_path / "cal.yaml", tmp_path / "overlay.png"
    argv = ["--camera", str(full.camera_file), "--arena", str(full.arena_file), "--image", str(image)]
    assert calibrate.main([*argv, "--out", str(out), "--overlay", str(overlay)]) == 0
    text = capsys.readouterr().out
    assert "reprojection error: RMS" in text and " px" in text and "mm" in text
    pose = load_camera_pose(out, full.camera)
    assert np.linalg.norm(pose.center_world - full.pose.center_world) < 0.003
    data = yaml.safe_load(out.read_text())
    assert data["markers_used"] == sorted(full.arena.floor_ids) and data["reprojection_rms_px"] < 0.4
    ov = cv2.imread(str(overlay))
    assert ov.shape == (1080, 1920, 3)
    # The overlay draws in colour (detections, axes, reprojected corners) on the grey frame.
    assert int(np.count_nonzero(ov[:, :, 1].astype(int) - ov[:, :, 0].astype(int) > 60)) > 500


def test_calibrate_cli_refuses_too_few_markers_with_exit_code_2(small: Setup, tmp_path: Path) -> None:
    two = SceneRenderer(small.camera, small.pose, _arena_ids(small.arena, {40, 42}), small.robots, seed=1)
    image = tmp_path / "two.png"
    cv2.imwrite(str(image), two.render({}))
    overlay = tmp_path / "why.png"
    proc = subprocess.run(
        [
            str(VENV_BIN / "overhead-calibrate"),
            "--camera",
            str(small.camera_file),
            "--arena",
            str(small.arena_file),
            "--image",
            str(image),
            "--out",
            str(tmp_path / "cal.yaml"),
            "--overlay",
            str(overlay),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert lines[0].startswith("overhead-calibrate: error: camera pose needs >= 3 distinct floor markers")
    assert not (tmp_path / "cal.yaml").exists()
    assert overlay.exists()  # still drawn, to show what was seen


def test_calibrate_cli_with_a_calibration_of_the_wrong_image_size(
    full: Setup, small_renderer: SceneRenderer, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    image = tmp_path / "half.png"
    cv2.imwrite(str(image), small_renderer.render({}))
    argv = ["--camera", str(full.camera_file), "--arena", str(full.arena_file), "--image", str(image)]
    assert calibrate.main([*argv, "--out", str(tmp_path / "c.yaml")]) == 2
    err = capsys.readouterr().err
    assert "image half.png is 960x540 px" in err and "1920x1080" in err and len(err.strip().splitlines()) == 1
