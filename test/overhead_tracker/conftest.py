"""Fixtures of the tracker tests: the shipped configuration, renderers, and a reduced-resolution setup.

Full resolution (1920x1080, the shipped camera and 80 mm markers) is used where a test is about
accuracy; elsewhere the same lens at half resolution (960x540) with 160 mm robot markers keeps the
markers at the same size in pixels and the tests fast.
"""

from __future__ import annotations

import sys
from pathlib import Path

# The test modules import the helpers of tracker_testlib.py by name; with --import-mode=importlib
# pytest does not put this directory on sys.path, so do it here (conftest is imported first).
_HERE = str(Path(__file__).resolve().parent)
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)

import pytest  # noqa: E402
import yaml  # noqa: E402
from tracker_testlib import ARENA_FILE, CAMERA_FILE, ROBOTS_FILE, SMALL_MARKER_M, TRUE_POSE_FILE, Setup  # noqa: E402

from overhead_tracker.calibration import load_camera_pose  # noqa: E402
from overhead_tracker.camera import load_camera  # noqa: E402
from overhead_tracker.config import load_arena, load_robots, robots_from_mapping  # noqa: E402
from overhead_tracker.render import SceneRenderer  # noqa: E402


@pytest.fixture(scope="session")
def full() -> Setup:
    """The shipped synthetic camera, arena and robots at full resolution."""
    cam = load_camera(CAMERA_FILE)
    return Setup(
        cam,
        load_camera_pose(TRUE_POSE_FILE, cam),
        load_arena(ARENA_FILE),
        load_robots(ROBOTS_FILE),
        CAMERA_FILE,
        ARENA_FILE,
        ROBOTS_FILE,
        TRUE_POSE_FILE,
    )


@pytest.fixture(scope="session")
def small(full: Setup, tmp_path_factory: pytest.TempPathFactory) -> Setup:
    """The same lens at 960x540 px with 160 mm robot markers; files in a session temp dir."""
    d = tmp_path_factory.mktemp("small_setup")
    cam = full.camera.scaled(0.5)
    camera_file = d / "camera_small.yaml"
    camera_file.write_text(yaml.safe_dump(cam.to_mapping(), sort_keys=False))
    robots_map = {
        "robots": {
            r.robot_id: {
                "marker_id": r.marker_id,
                "marker_size": SMALL_MARKER_M,
                "marker_height": r.marker_height_m,
            }
            for r in full.robots.robots
        }
    }
    robots_file = d / "robots_small.yaml"
    robots_file.write_text(yaml.safe_dump(robots_map))
    pose_file = d / "cal_small.yaml"
    pose_file.write_text(
        yaml.safe_dump(
            {
                "image_width": cam.width_px,
                "image_height": cam.height_px,
                "rvec": list(full.pose.rvec),
                "tvec": list(full.pose.tvec),
            }
        )
    )
    return Setup(
        cam,
        full.pose,
        full.arena,
        robots_from_mapping(robots_map),
        camera_file,
        ARENA_FILE,
        robots_file,
        pose_file,
    )


@pytest.fixture(scope="session")
def full_renderer(full: Setup) -> SceneRenderer:
    return SceneRenderer(full.camera, full.pose, full.arena, full.robots, seed=3)


@pytest.fixture(scope="session")
def small_renderer(small: Setup) -> SceneRenderer:
    return SceneRenderer(small.camera, small.pose, small.arena, small.robots, seed=4)
