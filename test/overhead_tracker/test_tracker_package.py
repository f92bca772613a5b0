"""Package rules: algorithms never import rclpy; the shipped parameter file matches the node's parameters."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import yaml
from tracker_testlib import CONFIG

from overhead_tracker.live_config import LiveConfig

PURE_MODULES = [
    "overhead_tracker",
    "overhead_tracker.baseline",
    "overhead_tracker.bench",
    "overhead_tracker.calibration",
    "overhead_tracker.camera",
    "overhead_tracker.cli.calibrate",
    "overhead_tracker.cli.calibrate_intrinsics",
    "overhead_tracker.cli.tracker",
    "overhead_tracker.config",
    "overhead_tracker.detection",
    "overhead_tracker.geometry",
    "overhead_tracker.inputs",
    "overhead_tracker.intrinsics",
    "overhead_tracker.live_config",
    "overhead_tracker.offline",
    "overhead_tracker.overlay",
    "overhead_tracker.render",
    "overhead_tracker.rosimage",
    "overhead_tracker.settings",
    "overhead_tracker.sources",
    "overhead_tracker.status",
    "overhead_tracker.tracker",
]


def test_no_module_but_the_node_imports_rclpy() -> None:
    code = (
        "import sys\n"
        f"for m in {PURE_MODULES!r}:\n"
        "    __import__(m)\n"
        "ros = ('rclpy', 'geometry_msgs', 'sensor_msgs', 'std_msgs', 'diagnostic_msgs')\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ros)\n"
        "print(bad)\n"
        "sys.exit(1 if bad else 0)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_shipped_params_file_names_only_node_parameters() -> None:
    data = yaml.safe_load((CONFIG / "tracker_synthetic.params.yaml").read_text())
    params = data["/**"]["ros__parameters"]
    fields = {f.name for f in dataclasses.fields(LiveConfig)}
    assert set(params) <= fields, set(params) - fields
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in params.items()}
    cfg = LiveConfig(**values)
    cfg.validate()
    assert cfg.source == "synthetic" and cfg.robots == ("jetbot1", "jetbot2", "jetbot3", "jetbot4")
