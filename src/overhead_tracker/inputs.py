"""Load and cross-check every input file of one tracker run (pure: no ROS).

Entry points
------------
:func:`load_inputs`
    Camera calibration, arena, robots, optional camera pose and settings -> :class:`Inputs`.
:func:`load_layout`, :func:`with_camera`
    The same in two steps, for intrinsics that arrive later (``sensor_msgs/CameraInfo``).
:func:`require_floor_markers`
    Check that an arena has enough floor markers to solve the camera pose.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .calibration import load_camera_pose
from .camera import CameraModel, CameraPose, load_camera
from .config import ArenaConfig, RobotsConfig, check_layout, load_arena, load_robots
from .exceptions import ConfigError
from .settings import CalibrationSettings, Settings, load_settings


@dataclass(frozen=True)
class Layout:
    """Arena, robots and settings: everything but the camera."""

    arena: ArenaConfig
    robots: RobotsConfig
    settings: Settings


def load_layout(
    arena_file: str | Path,
    robots_file: str | Path | None = None,
    settings_file: str | Path | None = None,
    robot_ids: tuple[str, ...] | list[str] | None = None,
) -> Layout:
    """Read and cross-check the arena, robots and settings files (see :func:`load_inputs`)."""
    arena = load_arena(arena_file)
    robots = load_robots(robots_file) if robots_file is not None else RobotsConfig(())
    if robot_ids:
        robots = robots.subset(list(robot_ids), "robots")
    check_layout(arena, robots)
    return Layout(arena, robots, load_settings(settings_file))


def with_camera(layout: Layout, camera: CameraModel, calibration_file: str | Path | None = None) -> Inputs:
    """The inputs of a layout seen by ``camera``, with the camera pose of ``calibration_file`` if given.

    Raises
    ------
    ConfigError
        If the camera pose file is malformed or was solved for another image size.
    """
    pose = load_camera_pose(calibration_file, camera) if calibration_file is not None else None
    return Inputs(camera, layout.arena, layout.robots, pose, layout.settings)


def require_floor_markers(arena: ArenaConfig, settings: CalibrationSettings, where: str) -> None:
    """Raise :class:`ConfigError` unless ``arena`` has the floor markers the camera-pose solve needs."""
    n = len(arena.floor_markers)
    if n < settings.min_floor_markers:
        raise ConfigError(
            f"{where}: the camera pose is solved from the floor markers, which needs >= "
            f"{settings.min_floor_markers}, but the arena has {n}; add them or give a calibration_file"
        )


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
    layout = load_layout(arena_file, robots_file, settings_file, robot_ids)
    return with_camera(layout, load_camera(camera_file), calibration_file)
