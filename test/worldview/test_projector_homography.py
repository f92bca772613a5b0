"""The floor -> projector homography is recovered on rendered frames, and its file is validated."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
import yaml

from floor_projector.cli import main as calibrate_main
from floor_projector.exceptions import ProjectorCalibrationError, ProjectorConfigError
from floor_projector.homography import (
    FloorHomography,
    PatternSettings,
    homography_from_mapping,
    load_homography,
    pattern_corners,
    pattern_image,
    solve_homography,
)
from overhead_tracker.calibration import CalibrationResult, PoseErrors, calibration_to_mapping
from overhead_tracker.detection import MarkerDetection, MarkerDetector

from .projector_testlib import TRACKER, errors_against_truth, make_lab


@pytest.fixture(scope="module")
def lab():
    return make_lab()


@pytest.fixture(scope="module")
def detections(lab):
    return MarkerDetector(lab.pattern.dictionary).detect(lab.frame)


def test_pattern_corners_are_where_the_image_draws_the_markers():
    p = PatternSettings(width_px=640, height_px=360, columns=4, rows=2, marker_px=70)
    img = pattern_image(p)
    found = {d.marker_id: d.corners_px for d in MarkerDetector(p.dictionary).detect(img)}
    assert sorted(found) == list(p.ids)
    for mid, c in pattern_corners(p).items():
        assert np.abs(found[mid] - c).max() < 0.35  # sub-pixel corners of a sharp image


def test_homography_recovered_from_the_camera_view_of_the_projected_pattern(lab, detections):
    seen = {d.marker_id for d in detections}
    assert len(seen) >= 12  # some markers fall on the boundary tape or beyond the camera's view
    cal = solve_homography(lab.camera, lab.solved_camera_pose, detections, lab.pattern)
    err = errors_against_truth(cal.homography, lab.truth)
    assert err["points"] > 4000
    assert err["px_rms"] < 0.3 and err["px_max"] < 0.8, err  # seed 1: 0.093 / 0.252 px
    assert err["mm_rms"] < 1.0 and err["mm_max"] < 2.5, err  # seed 1: 0.28 / 0.78 mm
    assert cal.rms_px < 1.0 and cal.floor_rms_mm < 3.0
    # w > 0 on the lit floor, 1 at the markers' centre
    _, ok = cal.homography.to_projector([[0.0, 0.0], [3.0, 1.0], [-3.0, -1.0]])
    assert ok.all()


def test_a_displaced_marker_is_rejected_and_the_rest_still_fit(lab, detections):
    moved = detections[3].marker_id
    tampered = [
        MarkerDetection(d.marker_id, d.corners_px + (12.0 if d.marker_id == moved else 0.0))
        for d in detections
    ]
    cal = solve_homography(lab.camera, lab.solved_camera_pose, tampered, lab.pattern)
    assert moved in cal.markers_rejected and moved not in cal.markers_used
    assert errors_against_truth(cal.homography, lab.truth)["px_max"] < 0.8


def test_too_few_markers_and_a_line_of_markers_are_refused(lab, detections):
    with pytest.raises(ProjectorCalibrationError, match=r"the camera saw 3 of 24"):
        solve_homography(lab.camera, lab.solved_camera_pose, detections[:3], lab.pattern)
    row = [d for d in detections if d.marker_id in (18, 19, 20, 21, 22, 23)]  # the bottom row: one line
    with pytest.raises(ProjectorCalibrationError, match="spread"):
        solve_homography(lab.camera, lab.solved_camera_pose, row, lab.pattern)


def test_a_wrong_camera_pose_is_caught_by_the_error_check(lab, detections):
    from overhead_tracker.camera import CameraPose

    off = CameraPose(lab.solved_camera_pose.rvec, tuple(np.add(lab.solved_camera_pose.tvec, (0.0, 0.0, 0.4))))
    # a camera 0.4 m off in height scales the floor points: still a homography, fits, but is wrong
    cal = solve_homography(lab.camera, off, detections, lab.pattern)
    assert errors_against_truth(cal.homography, lab.truth)["mm_max"] > 50.0


GOOD = {
    "projector_width": 1920,
    "projector_height": 1080,
    "homography": [[100, 0, 960], [0, -100, 540], [0, 0, 1]],
}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"homography": [[1, 0, 0], [0, 1, 0]]}, "homography must be 3 rows"),
        ({"homography": [[1, 0, 0], [0, 1, 0], [0, 0]]}, r"homography\[2\] must be a list of 3 numbers"),
        ({"homography": [[1, 0, 0], [0, 1, 0], [0, 0, ".nan"]]}, r"homography\[2\]\[2\] must be a number"),
        (
            {"homography": [[1, 0, 0], [0, 1, 0], [0, 0, float("nan")]]},
            r"homography\[2\]\[2\] must be finite",
        ),
        ({"homography": [[1, 2, 0], [2, 4, 0], [0, 0, 0]]}, "singular"),
        ({"projector_width": 0}, "projector_width must be > 0"),
        ({"projector_height": 10.5}, "projector_height must be an integer"),
        ({"colour": "red"}, "colour"),
        ({"homography": None}, "homography must be 3 rows"),
    ],
)
def test_bad_homography_files_are_refused_naming_the_key(change, message):
    with pytest.raises(ProjectorConfigError, match=message):
        homography_from_mapping({**GOOD, **change}, "P.yaml")


def test_missing_key_is_named():
    with pytest.raises(ProjectorConfigError, match="homography"):
        homography_from_mapping({"projector_width": 1, "projector_height": 1}, "P.yaml")


def test_calibrate_cli_writes_a_file_that_loads_to_the_solved_homography(lab, tmp_path, capsys):
    cv2.imwrite(str(tmp_path / "frame.png"), lab.frame)
    cal = tmp_path / "CAL.yaml"
    e = PoseErrors(0.0, 0.0, 0.0, 0.0, (), ())
    cal.write_text(
        yaml.safe_dump(calibration_to_mapping(lab.camera, CalibrationResult(lab.solved_camera_pose, e, ())))
    )
    assert calibrate_main(["pattern", "--out", str(tmp_path / "pattern.png")]) == 0
    assert np.array_equal(
        cv2.imread(str(tmp_path / "pattern.png"), cv2.IMREAD_GRAYSCALE), pattern_image(lab.pattern)
    )
    out = tmp_path / "PROJECTOR.yaml"
    argv = [
        "solve",
        "--camera",
        str(TRACKER / "camera_synthetic.yaml"),
        "--camera-pose",
        str(cal),
        "--image",
        str(tmp_path / "frame.png"),
        "--out",
        str(out),
        "--overlay",
        str(tmp_path / "o.png"),
    ]
    assert calibrate_main(argv) == 0
    text = capsys.readouterr().out
    assert "reprojection error: RMS" in text and "on the floor:" in text
    hom = load_homography(out)
    assert errors_against_truth(hom, lab.truth)["px_max"] < 0.8
    assert (tmp_path / "o.png").exists()


def _err_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_calibrate_cli_bad_inputs_exit_2_with_one_line(lab, tmp_path, capsys):
    cam = str(TRACKER / "camera_synthetic.yaml")
    pose = str(TRACKER / "calibration_synthetic.yaml")
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.zeros((100, 100), np.uint8))
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((1080, 1920), 90, np.uint8))
    out = str(tmp_path / "P.yaml")
    cases = [
        (
            [
                "solve",
                "--camera",
                cam,
                "--camera-pose",
                pose,
                "--image",
                str(tmp_path / "nope.png"),
                "--out",
                out,
            ],
            "cannot read",
        ),
        (["solve", "--camera", cam, "--camera-pose", pose, "--image", str(small), "--out", out], "100x100"),
        (
            ["solve", "--camera", cam, "--camera-pose", pose, "--image", str(blank), "--out", out],
            "saw 0 of 24",
        ),
        (["solve", "--camera", cam, "--camera-pose", cam, "--image", str(blank), "--out", out], "rvec"),
        (["pattern", "--out", out + ".png", "--grid", "9x8"], "does not fit"),
        (["pattern", "--out", out + ".png", "--grid", "6by4"], "--grid must be WxH"),
        (["pattern", "--out", out + ".png", "--grid", "11x10"], "DICT_5X5_100 has ids 0..99"),
        (["pattern", "--out", str(tmp_path / "no" / "p.png")], "no directory"),
    ]
    for argv, msg in cases:
        assert calibrate_main(argv) == 2, argv
        line = _err_line(capsys)
        assert line.startswith("formation-projector-calibrate: error:") and msg in line, (argv, line)
    assert not (tmp_path / "P.yaml").exists()


def test_px_per_m_and_footprint_of_a_known_homography():
    h = FloorHomography([[100, 0, 960], [0, -100, 540], [0, 0, 1]], 1920, 1080)
    assert h.px_per_m((1.0, 2.0)) == pytest.approx(100.0)
    fp = h.floor_footprint()
    assert np.allclose(fp[0], [-9.605, 5.405]) and np.allclose(fp[2], [9.595, -5.395])
    assert math.isclose(h.to_projector([[1.0, 1.0]])[0][0, 1], 440.0)
