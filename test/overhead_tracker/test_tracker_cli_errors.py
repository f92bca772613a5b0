"""Bad files given to the tracker's console scripts: one line ``prog: error: ...``, exit 2, no traceback.

Inputs that are missing, a directory, binary (not UTF-8), not YAML, or undecodable images; outputs in
a directory that does not exist, or of an unknown image format.
"""

from __future__ import annotations

import os
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from tracker_testlib import ARENA_FILE, CAMERA_FILE, ROBOTS_FILE, VENV_BIN

from overhead_tracker import bench
from overhead_tracker.cli import calibrate, calibrate_intrinsics, tracker

PNG_BYTES = b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4


@pytest.fixture()
def files(tmp_path: Path) -> dict[str, Path]:
    binary = tmp_path / "camera.yaml"
    binary.write_bytes(PNG_BYTES)
    garbage = tmp_path / "garbage.yaml"
    garbage.write_text("camera_matrix: [1, 2\n  - : :\n")
    frames = tmp_path / "frames"
    frames.mkdir()
    cv2.imwrite(str(frames / "a.png"), np.zeros((1080, 1920), np.uint8))
    broken = tmp_path / "broken.png"
    broken.write_bytes(b"not an image at all")
    return {
        "binary": binary,
        "garbage": garbage,
        "dir": tmp_path / "frames",
        "missing": tmp_path / "nope.yaml",
        "frames": frames,
        "broken": broken,
        "nodir_out": tmp_path / "no_such_dir" / "out.yaml",
    }


def _one_line(main: Callable[[list[str]], int], argv: list[str], prog: str, capsys: Any) -> str:
    rc = main(argv)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and lines[0].startswith(f"{prog}: error: "), err
    assert "Traceback" not in err
    return lines[0]


def _offline(files: dict[str, Path], tmp: Path, **over: Any) -> list[str]:
    args = {
        "--images": str(files["frames"] / "*.png"),
        "--camera": str(CAMERA_FILE),
        "--arena": str(ARENA_FILE),
        "--robots": str(ROBOTS_FILE),
        "--out": str(tmp / "poses.jsonl"),
    }
    args.update({k: str(v) for k, v in over.items()})
    return ["--offline", *[x for kv in args.items() for x in kv]]


@pytest.mark.parametrize(
    ("option", "which", "expected"),
    [
        ("--camera", "binary", "not a text file (binary data, or not UTF-8)"),
        ("--camera", "garbage", "is not valid YAML"),
        ("--camera", "dir", "it is a directory, not a file"),
        ("--robots", "missing", "No such file or directory"),
        ("--arena", "binary", "not a text file"),
        ("--settings", "binary", "not a text file"),
        ("--calibration", "garbage", "is not valid YAML"),
        ("--out", "nodir_out", "cannot write"),
    ],
)
def test_offline_tracker_reports_bad_files_in_one_line(
    files: dict[str, Path], tmp_path: Path, capsys: Any, option: str, which: str, expected: str
) -> None:
    argv = _offline(files, tmp_path, **{option: files[which]})
    line = _one_line(tracker.main, argv, "overhead-tracker", capsys)
    assert expected in line and str(files[which].name) in line


def test_offline_tracker_with_no_images(files: dict[str, Path], tmp_path: Path, capsys: Any) -> None:
    argv = _offline(files, tmp_path, **{"--images": tmp_path / "none" / "*.png"})
    assert "no image files match" in _one_line(tracker.main, argv, "overhead-tracker", capsys)


@pytest.mark.parametrize(
    ("option", "which", "expected"),
    [
        ("--camera", "binary", "not a text file"),
        ("--arena", "missing", "No such file or directory"),
        ("--image", "broken", "cannot decode broken.png"),
        ("--image", "missing", "cannot read"),
        ("--out", "nodir_out", "directory"),
        ("--overlay", "nodir_out", "directory"),
    ],
)
def test_calibrate_reports_bad_files_in_one_line(
    files: dict[str, Path], tmp_path: Path, capsys: Any, option: str, which: str, expected: str
) -> None:
    args = {
        "--camera": str(CAMERA_FILE),
        "--arena": str(ARENA_FILE),
        "--image": str(files["frames"] / "a.png"),
        "--out": str(tmp_path / "cal.yaml"),
    }
    args[option] = str(files[which])
    line = _one_line(calibrate.main, [x for kv in args.items() for x in kv], "overhead-calibrate", capsys)
    assert expected in line


def test_calibrate_overlay_of_an_unknown_format(files: dict[str, Path], tmp_path: Path, capsys: Any) -> None:
    argv = [
        "--camera", str(CAMERA_FILE), "--arena", str(ARENA_FILE), "--image", str(files["frames"] / "a.png"),
        "--out", str(tmp_path / "cal.yaml"), "--overlay", str(tmp_path / "overlay.xyz"),
    ]  # fmt: skip
    line = _one_line(calibrate.main, argv, "overhead-calibrate", capsys)
    assert "cannot write --overlay" in line and "'.xyz' is not an image format" in line  # before any work


BOARD = ["--squares", "7", "5", "--square-size", "0.04", "--marker-size", "0.03"]


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        (["--images", "{frames}/*.png", "--out", "{nodir_out}"], "does not exist"),
        (["--images", "{frames}/*.png", "--out", "{dir}"], "it is a directory"),
        (["--images", "{frames}/*.nothing", "--out", "{tmp}/c.yaml"], "no image files match"),
        (
            ["--images", "{frames}/*.png", "--out", "{tmp}/c.yaml", "--settings", "{binary}"],
            "not a text file",
        ),
        (["--board-image", "{nodir_out}.png"], "cannot write"),
        (["--board-image", "{tmp}/board.jpg"], "must be a .png file"),
        (["--images", "{frames}/*.png"], "--out (the camera calibration YAML to write) is required"),
        ([], "give --images or --device"),
        (
            ["--images", "{frames}/*.png", "--out", "{tmp}/c.yaml", "--square-size", "0.02"],
            "smaller than the square",
        ),
        (
            ["--images", "{frames}/*.png", "--out", "{tmp}/c.yaml", "--dictionary", "DICT_3X3_5"],
            "unknown ArUco",
        ),
    ],
)
def test_calibrate_intrinsics_reports_bad_input_in_one_line(
    files: dict[str, Path], tmp_path: Path, capsys: Any, extra: list[str], expected: str
) -> None:
    fmt = {k: str(v) for k, v in files.items()} | {"tmp": str(tmp_path)}
    argv = [*BOARD, *[x.format(**fmt) for x in extra]]
    line = _one_line(calibrate_intrinsics.main, argv, "overhead-calibrate-intrinsics", capsys)
    assert expected in line


def test_bench_json_in_a_missing_directory(files: dict[str, Path], capsys: Any) -> None:
    line = _one_line(bench.main, ["--json", str(files["nodir_out"])], "tracker-bench", capsys)
    assert "does not exist" in line


def test_console_script_prints_one_line_for_a_binary_file(files: dict[str, Path], tmp_path: Path) -> None:
    proc = subprocess.run(
        [str(VENV_BIN / "overhead-tracker"), *_offline(files, tmp_path, **{"--robots": files["binary"]})],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ},
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"overhead-tracker: error: cannot read {files['binary']}: not a text file (binary data, or not UTF-8)"
    ]
