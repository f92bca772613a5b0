"""``overhead-tracker --offline`` end to end on a folder of rendered frames."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import cv2
import pytest
from tracker_testlib import SMALL_MARKER_M, VENV_BIN, Setup

from overhead_tracker.cli import tracker as tracker_cli
from overhead_tracker.render import MarkerPlacement, SceneRenderer

TRUTH = {
    "f_00.png": {"jetbot1": (-2.0, 0.5, 0.2), "jetbot2": (1.0, -0.8, -1.0), "jetbot3": (2.9, 1.4, 3.0)},
    "f_01.png": {"jetbot1": (-1.9, 0.5, 0.3), "jetbot2": (1.0, -0.7, -1.1), "jetbot3": (2.9, 1.3, 3.1)},
    "f_03.png": {"jetbot1": (-1.8, 0.5, 0.4), "jetbot3": (2.8, 1.2, -3.1)},
    "f_04.png": {"jetbot1": (-1.7, 0.5, 0.5), "jetbot2": (1.0, -0.5, -1.3), "jetbot3": (-2.9, -1.4, 1.0)},
}
CORRUPT = "f_02.png"
DUPLICATE = "f_04.png"  # jetbot2's id appears twice in this frame


@pytest.fixture(scope="module")
def frames(small: Setup, small_renderer: SceneRenderer, tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("offline_frames")
    for name, poses in TRUTH.items():
        extra = [MarkerPlacement(2, -1.0, 1.0, 0.0, SMALL_MARKER_M, 0.1)] if name == DUPLICATE else []
        cv2.imwrite(str(d / name), small_renderer.render(poses, extra_markers=extra))
    (d / CORRUPT).write_bytes(b"\x89PNG\r\n\x1a\n" + b"not really a png" * 20)
    (d / "notes.txt").write_text("not an image, not matched by *.png")
    return d


def _run(small: Setup, frames: Path, out: Path, *extra: str) -> list[dict]:
    argv = [
        "--offline",
        "--images",
        str(frames / "*.png"),
        "--camera",
        str(small.camera_file),
        "--arena",
        str(small.arena_file),
        "--robots",
        str(small.robots_file),
        "--out",
        str(out),
        *extra,
    ]
    assert tracker_cli.main(argv) == 0
    return [json.loads(line) for line in out.read_text().splitlines()]


@pytest.mark.parametrize("with_calibration", [False, True])
def test_offline_cli_end_to_end(small: Setup, frames: Path, tmp_path: Path, with_calibration: bool) -> None:
    extra = ["--calibration", str(small.pose_file)] if with_calibration else []
    lines = _run(small, frames, tmp_path / "poses.jsonl", *extra)
    assert [rec["frame"] for rec in lines] == ["f_00.png", "f_01.png", "f_02.png", "f_03.png", "f_04.png"]
    by_name = {rec["frame"]: rec for rec in lines}
    bad = by_name[CORRUPT]
    assert bad["poses"] == {} and bad["missing"] == ["jetbot1", "jetbot2", "jetbot3", "jetbot4"]
    assert "cannot decode" in bad["error"]
    for name, truth in TRUTH.items():
        rec = by_name[name]
        assert rec["camera_pose"] == ("fixed" if with_calibration else "this_frame")
        expected = set(truth) - ({"jetbot2"} if name == DUPLICATE else set())
        assert set(rec["poses"]) == expected
        assert set(rec["missing"]) == {"jetbot1", "jetbot2", "jetbot3", "jetbot4"} - expected
        for rid, (x, y, th) in truth.items():
            if rid in expected:
                px, py, pth = rec["poses"][rid]
                assert math.hypot(px - x, py - y) < 0.004
                assert abs(math.remainder(pth - th, 2 * math.pi)) < math.radians(1.5)
        assert rec["reasons"]["jetbot4"] == "not_seen"
    assert by_name[DUPLICATE]["reasons"]["jetbot2"] == "duplicate_marker_id"
    assert by_name["f_03.png"]["reasons"]["jetbot2"] == "not_seen"


def test_offline_cli_errors_exit_2_with_one_line(
    small: Setup, full: Setup, frames: Path, tmp_path: Path
) -> None:
    base = ["--offline", "--arena", str(small.arena_file), "--robots", str(small.robots_file)]
    base += ["--out", str(tmp_path / "o.jsonl")]
    cases = [
        (
            ["--images", str(frames / "*.png"), "--camera", str(full.camera_file)],
            "is 960x540 px but the camera",
        ),
        (
            ["--images", str(tmp_path / "none*.png"), "--camera", str(small.camera_file)],
            "no image files match",
        ),
        (
            [
                "--images",
                str(frames),
                "--camera",
                str(small.camera_file),
                "--calibration",
                str(full.pose_file),
            ],
            "solved for 1920x1080 px images",
        ),
    ]
    for args, words in cases:
        proc = subprocess.run(
            [str(VENV_BIN / "overhead-tracker"), *base, *args], capture_output=True, text=True, timeout=60
        )
        assert proc.returncode == 2, proc.stderr
        assert words in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
        assert proc.stderr.startswith("overhead-tracker: error: ")
