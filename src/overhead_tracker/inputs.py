"""Load and cross-check every input file of one tracker run (pure: no ROS).

Entry points
------------
:func:`load_inputs`
    Camera calibration, arena, robots, optional camera pose and settings -> :class:`Inputs`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .calibration import load_camera_pose
from .camera import CameraModel, CameraPose, load_camera
from .config import ArenaConfig, RobotsConfig, check_layout, load_arena, load_robots
from .settings import Settings, load_settings


@dataclass(frozen=True)
class Inputs:
    """Everything a tracker needs, validated together."""

    camera: CameraModel
    arena: ArenaConfig
    robots: RobotsConfig
    camera_pose: CameraPose | None
    settings: Settings


def load_inputs(
    camera_file: str | Path,
    arena_file: str | Path,
    robots_file: str | Path | None = None,
    calibration_file: str | Path | None = None,
    settings_file: str | Path | None = None,
    robot_ids: tuple[str, ...] | list[str] | None = None,
) -> Inputs:
    """Read and cross-check the input files.

    Parameters
    ----------
    camera_file, arena_file : path
        ROS camera calibration and ``arena.yaml``.
    robots_file : path or None
        ``robots.yaml`` (None: no robots, e.g. for calibration).
    calibration_file : path or None
        ``CAL.yaml``; its image size must match the camera calibration.
    settings_file : path or None
    robot_ids : sequence of str or None
        Keep only these robots (None or empty: all).

    Raises
    ------
    ConfigError
        Naming the file, the key and the value.
    """
    camera = load_camera(camera_file)
    arena = load_arena(arena_file)
    robots = load_robots(robots_file) if robots_file is not None else RobotsConfig(())
    if robot_ids:
        robots = robots.subset(list(robot_ids), "robots")
    check_layout(arena, robots)
    pose = load_camera_pose(calibration_file, camera) if calibration_file is not None else None
    return Inputs(camera, arena, robots, pose, load_settings(settings_file))
