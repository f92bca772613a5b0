"""Validation of every input: clear errors naming the key and the value."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import pytest
import yaml
from tracker_testlib import ARENA_FILE, CAMERA_FILE, ROBOTS_FILE, TRUE_POSE_FILE

from overhead_tracker.calibration import camera_pose_from_mapping, load_camera_pose
from overhead_tracker.camera import camera_from_mapping, load_camera
from overhead_tracker.config import (
    arena_from_mapping,
    check_layout,
    dictionary_size,
    load_arena,
    load_robots,
    robots_from_mapping,
)
from overhead_tracker.exceptions import ConfigError, ImageSizeError, TrackerError
from overhead_tracker.live_config import LiveConfig
from overhead_tracker.settings import DetectorSettings, TrackerSettings, load_settings


def _arena(**over: Any) -> dict[str, Any]:
    base: dict[str, Any] = {
        "aruco_dictionary": "DICT_4X4_50",
        "floor_markers": {
            20: {"center": [-3.0, -1.4], "size": 0.15},
            21: {"center": [3.0, 1.4], "size": 0.15},
        },
    }
    base.update(over)
    return base


def _robots(**over: Any) -> dict[str, Any]:
    spec = {"marker_id": 1, "marker_size": 0.08, "marker_height": 0.10}
    spec.update(over)
    return {"robots": {"jetbot1": spec}}


def _camera() -> dict[str, Any]:
    return yaml.safe_load(CAMERA_FILE.read_text())


def test_shipped_configuration_loads_and_is_consistent() -> None:
    arena = load_arena(ARENA_FILE)
    robots = load_robots(ROBOTS_FILE)
    cam = load_camera(CAMERA_FILE)
    pose = load_camera_pose(TRUE_POSE_FILE, cam)
    check_layout(arena, robots)
    assert robots.ids == ("jetbot1", "jetbot2", "jetbot3", "jetbot4")
    assert [r.marker_id for r in robots.robots] == [1, 2, 3, 4]
    assert all(r.marker_size_m == 0.08 and r.marker_height_m == 0.10 for r in robots.robots)
    assert (cam.width_px, cam.height_px) == (1920, 1080)
    assert arena.extent_m == ((-3.5, 3.5), (-1.5, 1.5))
    assert len(arena.floor_markers) >= 6 and all(m.size_m == 0.15 for m in arena.floor_markers)
    # Floor markers near the corners and edges of the 7 x 3 m floor.
    assert all(abs(m.center_m[0]) > 3.0 or abs(m.center_m[1]) > 1.3 for m in arena.floor_markers)
    assert pose.center_world[2] == pytest.approx(3.2, abs=1e-6)


def test_the_exception_base_is_shared() -> None:
    assert issubclass(ConfigError, TrackerError) and issubclass(ImageSizeError, ConfigError)


@pytest.mark.parametrize(
    ("data", "words"),
    [
        (_arena(aruco_dictionary="DICT_4X4_51"), ["aruco_dictionary", "DICT_4X4_51"]),
        (_arena(aruco_dictionary="DICT_9X9_50"), ["unknown ArUco dictionary", "DICT_9X9_50"]),
        (
            _arena(floor_markers={20: {"center": [0, 0], "size": 0.0}}),
            ["floor_markers.20.size", "> 0", "0.0"],
        ),
        (_arena(floor_markers={20: {"center": [0, 0], "size": -0.15}}), ["floor_markers.20.size", "-0.15"]),
        (_arena(floor_markers={20: {"center": [math.nan, 0], "size": 0.15}}), ["center[0]", "finite", "nan"]),
        (_arena(floor_markers={20: {"center": [0, 0, 0], "size": 0.15}}), ["center", "2 numbers"]),
        (_arena(floor_markers={60: {"center": [0, 0], "size": 0.15}}), ["marker id 60", "0..49"]),
        (_arena(floor_markers={20: {"centre": [0, 0], "size": 0.15}}), ["unknown key", "centre"]),
        (_arena(floor_markers={"x": {"center": [0, 0], "size": 0.15}}), ["floor_markers key 'x'", "integer"]),
        (_arena(extent={"x": [1, -1], "y": [-1, 1]}), ["extent", "x[0] < x[1]"]),
        ({"floor_markers": {}}, ["missing required key", "aruco_dictionary"]),
    ],
)
def test_arena_errors_name_the_key_and_value(data: dict[str, Any], words: list[str]) -> None:
    with pytest.raises(ConfigError) as ei:
        arena_from_mapping(data, "arena.yaml")
    msg = str(ei.value)
    assert msg.startswith("arena.yaml")
    for w in words:
        assert w in msg


@pytest.mark.parametrize(
    ("data", "words"),
    [
        (_robots(marker_size=0), ["robots.jetbot1.marker_size", "> 0"]),
        (_robots(marker_size=math.nan), ["marker_size", "finite", "nan"]),
        (_robots(marker_height=-0.1), ["marker_height", ">= 0", "-0.1"]),
        (_robots(marker_id=1.5), ["marker_id", "integer", "1.5"]),
        (_robots(marker_id=True), ["marker_id", "integer", "True"]),
        (_robots(colour="red"), ["unknown key", "colour"]),
        (
            {"robots": {"jet bot": {"marker_id": 1, "marker_size": 0.08, "marker_height": 0.1}}},
            ["ROS name", "jet bot"],
        ),
        ({"robots": {}}, ["at least one robot"]),
        (
            {
                "robots": {
                    "a": {"marker_id": 3, "marker_size": 0.08, "marker_height": 0.1},
                    "b": {"marker_id": 3, "marker_size": 0.08, "marker_height": 0.1},
                }
            },
            ["robots.b.marker_id", "marker id 3", "also the marker of a"],
        ),
    ],
)
def test_robot_errors_name_the_key_and_value(data: dict[str, Any], words: list[str]) -> None:
    with pytest.raises(ConfigError) as ei:
        robots_from_mapping(data, "robots.yaml")
    for w in words:
        assert w in str(ei.value)


def test_marker_id_shared_by_floor_and_robot_is_rejected() -> None:
    arena = arena_from_mapping(_arena())
    robots = robots_from_mapping(_robots(marker_id=21))
    with pytest.raises(ConfigError, match=r"robots\.jetbot1\.marker_id: marker id 21 is also a floor marker"):
        check_layout(arena, robots)
    with pytest.raises(ConfigError, match="outside DICT_4X4_50"):
        check_layout(arena, robots_from_mapping(_robots(marker_id=50)))


def test_dictionary_sizes() -> None:
    assert dictionary_size("DICT_4X4_50") == 50
    assert dictionary_size("DICT_6X6_1000") == 1000
    assert dictionary_size("DICT_APRILTAG_36h11") == 587


@pytest.mark.parametrize(
    ("edit", "words"),
    [
        (lambda c: c["camera_matrix"].update(rows=2, cols=3), ["camera_matrix must be 3x3", "rows=2"]),
        (lambda c: c["camera_matrix"].update(data=[1.0] * 8), ["camera_matrix.data", "9 numbers", "8"]),
        (lambda c: c["camera_matrix"]["data"].__setitem__(0, math.nan), ["camera_matrix.data[0]", "nan"]),
        (lambda c: c["camera_matrix"]["data"].__setitem__(0, -905.0), ["fx > 0"]),
        (lambda c: c.update(distortion_model="equidistant"), ["distortion_model 'equidistant'", "plumb_bob"]),
        (
            lambda c: c["distortion_coefficients"].update(cols=3, data=[0.0, 0.0, 0.0]),
            ["plumb_bob takes 4 or 5", "got 3"],
        ),
        (
            lambda c: c["projection_matrix"].update(rows=3, cols=3, data=[0.0] * 9),
            ["projection_matrix must be 3x4"],
        ),
        (lambda c: c.update(image_width=0), ["image_width", "> 0"]),
        (lambda c: c.pop("camera_matrix"), ["missing required key", "camera_matrix"]),
        (lambda c: c.update(lens="wide"), ["unknown key", "lens"]),
    ],
)
def test_camera_calibration_errors(edit: Any, words: list[str]) -> None:
    c = _camera()
    edit(c)
    with pytest.raises(ConfigError) as ei:
        camera_from_mapping(c, "cam.yaml")
    for w in words:
        assert w in str(ei.value)


def test_camera_pose_file_with_the_wrong_image_size_is_a_clear_error(tmp_path: Path) -> None:
    cam = load_camera(CAMERA_FILE)
    data = yaml.safe_load(TRUE_POSE_FILE.read_text())
    data.update(image_width=1280, image_height=720)
    with pytest.raises(ImageSizeError) as ei:
        camera_pose_from_mapping(data, cam, "cal.yaml")
    assert "1280x720" in str(ei.value) and "1920x1080" in str(ei.value)
    with pytest.raises(ConfigError, match="rvec"):
        camera_pose_from_mapping({"tvec": [0, 0, 3]}, cam)
    with pytest.raises(ConfigError, match="below the floor"):
        camera_pose_from_mapping({"rvec": [0, 0, 0], "tvec": [0, 0, 3]}, cam)


def test_frame_of_the_wrong_size_is_a_clear_error() -> None:
    cam = load_camera(CAMERA_FILE)
    cam.check_image((1080, 1920, 3))
    with pytest.raises(ImageSizeError, match=r"frame is 960x540 px .* 1920x1080 px"):
        cam.check_image((540, 960))


def test_yaml_file_errors(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("robots: [unclosed\n")
    with pytest.raises(ConfigError, match="is not valid YAML"):
        load_robots(bad)
    with pytest.raises(ConfigError, match="cannot read"):
        load_robots(tmp_path / "missing.yaml")
    bad.write_text("- a list\n")
    with pytest.raises(ConfigError, match="top level must be a mapping"):
        load_arena(bad)


def test_settings_are_validated(tmp_path: Path) -> None:
    f = tmp_path / "s.yaml"
    f.write_text("tracker: {roi_margin_px: -1}\n")
    with pytest.raises(ConfigError, match=r"tracker\.roi_margin_px must be >= 0"):
        load_settings(f)
    f.write_text("detector: {threshold: 3}\n")
    with pytest.raises(ConfigError, match="unknown key"):
        load_settings(f)
    f.write_text("tracker: {full_search_period_frames: 10, roi_tracking: false}\n")
    s = load_settings(f)
    assert s.tracker == TrackerSettings(full_search_period_frames=10, roi_tracking=False)
    with pytest.raises(ConfigError, match="min_marker_perimeter_rate"):
        DetectorSettings(min_marker_perimeter_rate=0.0)


def test_decoding_settings_reach_the_opencv_detector(tmp_path: Path) -> None:
    from overhead_tracker.detection import _parameters

    d = DetectorSettings()
    p = _parameters(d, d.min_marker_perimeter_rate)
    assert p.perspectiveRemovePixelPerCell == 8  # not OpenCV's 4: small and blurred markers decode
    assert p.perspectiveRemoveIgnoredMarginPerCell == pytest.approx(0.3)
    f = tmp_path / "s.yaml"
    f.write_text(
        "detector: {perspective_remove_pixel_per_cell: 4, perspective_remove_ignored_margin_per_cell: 0.13}\n"
    )
    s = load_settings(f).detector
    p = _parameters(s, s.min_marker_perimeter_rate)
    assert (p.perspectiveRemovePixelPerCell, round(p.perspectiveRemoveIgnoredMarginPerCell, 6)) == (4, 0.13)
    f.write_text("detector: {perspective_remove_ignored_margin_per_cell: 0.5}\n")
    with pytest.raises(ConfigError, match="perspective_remove_ignored_margin_per_cell"):
        load_settings(f)


def test_live_parameters_are_validated() -> None:
    LiveConfig(source="synthetic").validate()
    with pytest.raises(ConfigError, match="parameter source is not set"):
        LiveConfig().validate()  # no default source: never a synthetic camera by accident
    with pytest.raises(ConfigError, match="source must be one of"):
        LiveConfig(source="webcam").validate()
    with pytest.raises(ConfigError, match="image_glob must be set"):
        LiveConfig(source="folder").validate()
    with pytest.raises(ConfigError, match="rate_hz must be >= 0"):
        LiveConfig(source="synthetic", rate_hz=-1.0).validate()
    with pytest.raises(ConfigError, match="rate_hz must be > 0 for the synthetic camera"):
        LiveConfig(source="synthetic", rate_hz=0.0).validate()
    with pytest.raises(ConfigError, match="capture_latency_s must be >= 0"):
        LiveConfig(source="synthetic", capture_latency_s=-0.01).validate()


@pytest.mark.parametrize(
    ("source", "extra"),
    [
        ("device", {}),
        ("video", {"video_path": "run.mp4"}),
        ("folder", {"image_glob": "frames/*.png"}),
        ("topic", {}),
    ],
)
def test_every_real_source_needs_its_intrinsics_and_camera_pose(source: str, extra: dict[str, str]) -> None:
    base = LiveConfig(source=source, **extra)
    assert base.intrinsics_source == "file"
    with pytest.raises(ConfigError, match=f"parameter camera_file must be set for source={source}") as ex:
        base.validate()
    assert "camera_info_topic" in str(ex.value) and "overhead-calibrate-intrinsics" in str(ex.value)
    with_camera = dataclasses.replace(base, camera_file="cam.yaml")
    with pytest.raises(ConfigError, match=f"parameter arena_file must be set for source={source}") as ex:
        with_camera.validate()
    assert "calibration_file" in str(ex.value)
    dataclasses.replace(with_camera, arena_file="lab_arena.yaml").validate()
    dataclasses.replace(with_camera, calibration_file="cal.yaml").validate()
    info = dataclasses.replace(base, camera_info_topic="camera/camera_info", calibration_file="cal.yaml")
    info.validate()
    assert info.intrinsics_source == "camera_info"
    with pytest.raises(ConfigError, match="both set"):
        dataclasses.replace(info, camera_file="cam.yaml").validate()


def test_the_synthetic_camera_takes_no_camera_info() -> None:
    cfg = LiveConfig(source="synthetic")
    assert cfg.intrinsics_source == "synthetic"
    with pytest.raises(ConfigError, match="camera_info_topic is for real sources"):
        dataclasses.replace(cfg, camera_info_topic="camera/camera_info").validate()
