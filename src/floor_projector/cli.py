"""``formation-projector-calibrate``: the floor -> projector homography, from one overhead-camera frame.

Usage::

    formation-projector-calibrate pattern --out pattern.png [--show [--display 1]] [PATTERN OPTIONS]
    formation-projector-calibrate solve --camera CAMERA.yaml --camera-pose CAL.yaml --image FRAME.png \\
        --out PROJECTOR.yaml [--overlay OUT.png] [PATTERN OPTIONS] [--min-markers N] [--max-rms-px PX]

PATTERN OPTIONS (the same for both steps): ``--size 1920x1080`` (the projector's native resolution),
``--grid 6x4`` (columns x rows of markers), ``--marker-px 180``, ``--dictionary DICT_5X5_100``,
``--first-id 0``.

Steps: ``pattern`` writes the ArUco pattern (and with ``--show`` shows it full screen on the
projector until Escape); with the pattern on the floor, grab one frame of the overhead camera (as for
``overhead-calibrate``); ``solve`` finds the markers, turns their corners into floor coordinates with
the camera's intrinsics (``CAMERA.yaml``) and pose over the floor (``CAL.yaml`` of
``overhead-calibrate``), fits the homography (:func:`floor_projector.homography.solve_homography`),
prints the markers used and the errors (projector pixels; millimetres on the floor) and writes
``PROJECTOR.yaml`` for ``formation-projector``.

Exit status: 0 on success, 2 for bad input or a calibration that fails (one line, no traceback).

Entry point: :func:`main`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from overhead_tracker.calibration import load_camera_pose
from overhead_tracker.camera import load_camera
from overhead_tracker.detection import MarkerDetection, MarkerDetector, to_gray
from overhead_tracker.exceptions import TrackerError
from overhead_tracker.sources import read_image

from .exceptions import ProjectorConfigError, ProjectorError
from .homography import (
    PatternSettings,
    SolveSettings,
    pattern_corners,
    pattern_image,
    save_homography,
    solve_homography,
)

PROG = "formation-projector-calibrate"


def _pair(text: str, what: str) -> tuple[int, int]:
    try:
        a, b = text.lower().split("x")
        return int(a), int(b)
    except ValueError:
        raise ProjectorConfigError(
            f"--{what} must be WxH (two integers, e.g. 1920x1080), got {text!r}"
        ) from None


def _pattern(args: argparse.Namespace) -> PatternSettings:
    w, h = _pair(args.size, "size")
    c, r = _pair(args.grid, "grid")
    p = PatternSettings(w, h, args.dictionary.upper(), c, r, args.marker_px, first_id=args.first_id)
    p.validate("pattern options")
    return p


def _add_pattern_options(p: argparse.ArgumentParser) -> None:
    d = PatternSettings()
    p.add_argument("--size", default=f"{d.width_px}x{d.height_px}", help="projector resolution WxH, px")
    p.add_argument("--grid", default=f"{d.columns}x{d.rows}", help="markers: columns x rows")
    p.add_argument("--marker-px", type=int, default=d.marker_px, help="marker side, projector px")
    p.add_argument("--dictionary", default=d.dictionary, help="ArUco dictionary of the pattern")
    p.add_argument("--first-id", type=int, default=d.first_id, help="id of the first marker")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG, description="Calibrate the floor projector with the overhead camera."
    )
    sub = p.add_subparsers(dest="command", required=True)
    pat = sub.add_parser("pattern", help="write (and show) the calibration pattern")
    pat.add_argument("--out", required=True, help="PNG of the pattern to write")
    pat.add_argument("--show", action="store_true", help="show it full screen until Escape")
    pat.add_argument("--display", type=int, default=0, help="display of the projector (with --show)")
    _add_pattern_options(pat)
    sol = sub.add_parser("solve", help="solve the homography from a camera frame of the pattern")
    sol.add_argument("--camera", required=True, help="camera intrinsics (ROS camera calibration YAML)")
    sol.add_argument("--camera-pose", required=True, help="camera pose over the floor (CAL.yaml)")
    sol.add_argument("--image", required=True, help="overhead-camera frame with the pattern projected")
    sol.add_argument("--out", required=True, help="PROJECTOR.yaml to write")
    sol.add_argument(
        "--overlay", help="PNG: the frame with the pattern markers found (green) and other markers (red)"
    )
    d = SolveSettings()
    sol.add_argument("--min-markers", type=int, default=d.min_markers, help="markers needed")
    sol.add_argument("--max-rms-px", type=float, default=d.max_rms_px, help="largest RMS error accepted, px")
    _add_pattern_options(sol)
    return p


def _check_writable(path: str) -> None:
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        raise ProjectorConfigError(f"cannot write {path}: no directory {parent}")


def run_pattern(args: argparse.Namespace) -> int:
    p = _pattern(args)
    _check_writable(args.out)
    img = pattern_image(p)
    if not cv2.imwrite(args.out, img):
        raise ProjectorConfigError(f"cannot write {args.out}")
    print(
        f"wrote {args.out}: {p.columns}x{p.rows} markers {p.ids[0]}..{p.ids[-1]} of {p.dictionary}, "
        f"{p.marker_px} px"
    )
    print(
        f"solve with the same options: --size {p.width_px}x{p.height_px} --grid {p.columns}x{p.rows} "
        f"--marker-px {p.marker_px} --dictionary {p.dictionary} --first-id {p.first_id}"
    )
    if args.show:
        import time

        from .display import FullScreen

        win = FullScreen(p.width_px, p.height_px, args.display, "formation-projector pattern")
        bgr = np.asarray(cv2.cvtColor(img, cv2.COLOR_GRAY2BGR), dtype=np.uint8)
        print("showing the pattern full screen; Escape or q in its window ends")
        try:
            while not win.closed:
                win.show(bgr)
                time.sleep(0.05)
        finally:
            win.close()
    return 0


def run_solve(args: argparse.Namespace) -> int:
    p = _pattern(args)
    s = SolveSettings(min_markers=args.min_markers, max_rms_px=args.max_rms_px)
    from formation_planner.config import Validator

    Validator(ProjectorConfigError).check_ranges(s, "solve options")
    for path in (args.out, *([args.overlay] if args.overlay else [])):
        _check_writable(path)
    camera = load_camera(args.camera)
    pose = load_camera_pose(args.camera_pose, camera)
    image = read_image(args.image)
    camera.check_image(image.shape, f"image {Path(args.image).name}")
    detections = MarkerDetector(p.dictionary).detect(to_gray(image))
    try:
        cal = solve_homography(camera, pose, detections, p, s)
    finally:
        if args.overlay:
            _overlay(args.overlay, image, detections, p)
    save_homography(args.out, cal, p, camera.name)
    known = set(pattern_corners(p))
    seen = sorted(d.marker_id for d in detections if d.marker_id in known)
    print(f"pattern markers seen: {len(seen)} of {len(known)} {seen}; used {list(cal.markers_used)}; "
          f"rejected {list(cal.markers_rejected)}")  # fmt: skip
    print(f"reprojection error: RMS {cal.rms_px:.3f} px, max {cal.max_px:.3f} px (projector)")
    print(f"on the floor:       RMS {cal.floor_rms_mm:.2f} mm, max {cal.floor_max_mm:.2f} mm")
    fp = cal.homography.floor_footprint()
    print(
        "projector lights the floor quadrilateral " + ", ".join(f"({x:.2f}, {y:.2f})" for x, y in fp) + " m"
    )
    print(f"wrote {args.out}" + (f" and {args.overlay}" if args.overlay else ""))
    return 0


def _overlay(
    path: str, image: NDArray[np.uint8], detections: Sequence[MarkerDetection], p: PatternSettings
) -> None:
    out = cv2.cvtColor(to_gray(image), cv2.COLOR_GRAY2BGR)
    known = set(p.ids)
    for d in detections:
        col = (0, 200, 0) if d.marker_id in known else (0, 0, 255)
        cv2.polylines(out, [np.round(d.corners_px).astype(np.int32).reshape(-1, 1, 2)], True, col, 2)
        c = d.corners_px.mean(axis=0)
        cv2.putText(out, str(d.marker_id), (int(c[0]), int(c[1])), cv2.FONT_HERSHEY_SIMPLEX, 0.8, col, 2)
    if not cv2.imwrite(path, out):
        raise ProjectorConfigError(f"cannot write overlay {path}")


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``formation-projector-calibrate``; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        return run_pattern(args) if args.command == "pattern" else run_solve(args)
    except (ProjectorError, TrackerError) as ex:
        print(f"{PROG}: error: {ex}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
