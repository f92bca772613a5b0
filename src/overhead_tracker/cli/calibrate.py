"""``overhead-calibrate``: solve the camera pose over the floor from one image of the floor markers.

Usage::

    overhead-calibrate --camera CAMERA.yaml --arena ARENA.yaml --image IMG --out CAL.yaml [--overlay OUT.png]
                       [--settings SETTINGS.yaml]

Prints the floor markers found and used, the RMS / max reprojection error in pixels and on the floor
in millimetres, and the camera centre; writes ``CAL.yaml`` (see :mod:`overhead_tracker.calibration`).
With fewer floor markers than the solve needs (default: 3 distinct markers not on one line, see
``CalibrationSettings``) it prints one line and exits with status 2, writing the overlay (if asked)
so the view can be checked. Every input error also exits 2 with one line.

Entry point: :func:`main`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import cv2

from .._validate import check_writable
from ..calibration import CalibrationResult, save_calibration, solve_camera_pose
from ..detection import MarkerDetector, to_gray
from ..exceptions import CalibrationError, OutputError, TrackerError
from ..inputs import load_inputs
from ..overlay import draw_calibration
from ..sources import read_image, write_image

PROG = "overhead-calibrate"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG, description="Solve the overhead camera's pose from the floor markers."
    )
    p.add_argument("--camera", required=True, help="ROS camera calibration YAML (intrinsics, distortion)")
    p.add_argument("--arena", required=True, help="arena.yaml (dictionary, floor markers)")
    p.add_argument("--image", required=True, help="an image of the floor markers")
    p.add_argument("--out", required=True, help="CAL.yaml to write (camera pose over the floor)")
    p.add_argument("--overlay", help="PNG showing the detected markers, reprojected corners and world axes")
    p.add_argument("--settings", help="optional settings YAML (detector, calibration sections)")
    return p


def _write_overlay(path: str, image: Any) -> None:
    write_image(path, image)


def run(args: argparse.Namespace) -> int:
    check_writable(args.out, "--out")
    if args.overlay:
        check_writable(args.overlay, "--overlay")
        if not cv2.haveImageWriter(args.overlay):
            suffix = Path(args.overlay).suffix or "no suffix"
            raise OutputError(
                f"cannot write --overlay {args.overlay}: {suffix!r} is not an image format (use .png)"
            )
    inputs = load_inputs(args.camera, args.arena, None, None, args.settings)
    image = read_image(args.image)
    inputs.camera.check_image(image.shape, f"image {Path(args.image).name}")
    detections = MarkerDetector(inputs.arena.dictionary, inputs.settings.detector).detect(to_gray(image))
    result: CalibrationResult | None = None
    try:
        result = solve_camera_pose(
            inputs.camera, inputs.arena, detections, inputs.settings.calibration, inputs.settings.detector
        )
    except CalibrationError as ex:
        if args.overlay:
            _write_overlay(
                args.overlay, draw_calibration(image, inputs.camera, inputs.arena, detections, None, str(ex))
            )
        raise
    save_calibration(args.out, inputs.camera, result)
    if args.overlay:
        _write_overlay(args.overlay, draw_calibration(image, inputs.camera, inputs.arena, detections, result))
    e = result.errors
    floor_seen = sorted(d.marker_id for d in detections if d.marker_id in inputs.arena.floor_ids)
    c = result.pose.center_world
    print(
        f"floor markers seen: {floor_seen}; used: {list(result.markers_used)}; "
        f"rejected: {list(result.markers_rejected)}"
    )
    print(f"reprojection error: RMS {e.rms_px:.3f} px, max {e.max_px:.3f} px")
    print(f"on the floor:       RMS {e.floor_rms_mm:.2f} mm, max {e.floor_max_mm:.2f} mm")
    print(f"camera centre:      ({c[0]:.4f}, {c[1]:.4f}, {c[2]:.4f}) m")
    print(f"wrote {args.out}" + (f" and {args.overlay}" if args.overlay else ""))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``overhead-calibrate``; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        return run(args)
    except TrackerError as ex:
        print(f"{PROG}: error: {ex}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
