"""Shared constants and helpers of the tracker tests (a plain module: test files import it by name)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from overhead_tracker.camera import CameraModel, CameraPose
from overhead_tracker.config import ArenaConfig, RobotsConfig

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config" / "tracker"
CAMERA_FILE = CONFIG / "camera_synthetic.yaml"
ARENA_FILE = CONFIG / "arena.yaml"
ROBOTS_FILE = CONFIG / "robots.yaml"
TRUE_POSE_FILE = CONFIG / "calibration_synthetic.yaml"
VENV_BIN = Path(os.environ.get("VIRTUAL_ENV", REPO / ".venv")) / "bin"

#: Robot markers of the half-resolution setup: twice the size, so as many pixels as 80 mm at full size.
SMALL_MARKER_M = 0.16


@dataclass(frozen=True)
class Setup:
    """One camera + layout, with the files written out (for the CLIs and the node)."""

    camera: CameraModel
    pose: CameraPose
    arena: ArenaConfig
    robots: RobotsConfig
    camera_file: Path
    arena_file: Path
    robots_file: Path
    pose_file: Path
