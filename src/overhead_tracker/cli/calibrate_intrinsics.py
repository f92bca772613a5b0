"""``overhead-calibrate-intrinsics``: a camera's intrinsics from views of a ChArUco board.

Usage::

    # print a board (its true size is printed on the sheet):
    overhead-calibrate-intrinsics --squares 7 5 --square-size 0.04 --marker-size 0.03 \\
        --dictionary DICT_5X5_100 --board-image board.png --dpi 300

    # calibrate from image files:
    overhead-calibrate-intrinsics --images 'calib/*.png' --squares 7 5 --square-size 0.04 \\
        --marker-size 0.03 --dictionary DICT_5X5_100 --out config/tracker/camera.yaml

    # capture views live from /dev/video0, then calibrate from them:
    overhead-calibrate-intrinsics --device 0 --save-dir calib --squares 7 5 --square-size 0.04 \\
        --marker-size 0.03 --dictionary DICT_5X5_100 --out camera.yaml [--every 15]

Writes the standard ROS camera-calibration YAML (``camera_calibration`` / ``camera_info_manager``
layout) that ``overhead-tracker`` (``camera_file``), ``overhead-calibrate`` (``--camera``) and ROS camera
drivers read. It prints every image's ChArUco corners, the coverage of the image, the intrinsics with
their standard deviations, the RMS reprojection error and the per-view errors. It refuses (exit 2, one
line on stderr, no file written) too few usable views, a board never seen near a corner of the image,
or an RMS error above ``--max-rms`` (see :class:`~overhead_tracker.settings.IntrinsicsSettings`).

``--device`` shows the camera in a window when OpenCV has a GUI (``opencv-python``; the headless
wheel has none) and always prints the coverage in the terminal. SPACE (or ``s``) saves the current view
into ``--save-dir``, ``--every K`` saves every K-th frame with the board in a new place, ``q`` stops; it
stops by itself once the views, the corner zones and ``target_coverage`` of the grid are covered, and
calibrates from the saved files (rerun later with ``--images 'SAVE_DIR/*.png'``).

Entry point: :func:`main`.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import os
import select
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np
from numpy.typing import NDArray

from .._validate import check_writable
from ..camera import save_camera
from ..detection import to_gray
from ..exceptions import ConfigError, ImageError, IntrinsicsError, OutputError, TrackerError
from ..intrinsics import (
    BoardSpec,
    CalibrationOutcome,
    CharucoView,
    ViewDetector,
    board_image,
    format_report,
    measure_coverage,
    outcome_header,
    png_bytes_with_dpi,
    run_intrinsic_calibration,
)
from ..settings import IntrinsicsSettings, load_settings
from ..sources import expand_images, read_image, write_image

PROG = "overhead-calibrate-intrinsics"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Calibrate a camera's intrinsics from views of a ChArUco board; print the board.",
    )
    src = p.add_argument_group("views (one of --images, --device; or only --board-image)")
    src.add_argument("--images", help="glob pattern (quote it) or directory of board views")
    src.add_argument("--device", help="capture views live from this V4L2 device (index or /dev/videoN)")
    src.add_argument(
        "--save-dir", help="with --device: directory the views are saved to (default calib_views)"
    )
    src.add_argument(
        "--every", type=int, default=0, help="with --device: save every K-th frame (0: keys only)"
    )
    src.add_argument(
        "--width", type=int, default=0, help="with --device: capture width, px (0: the device's)"
    )
    src.add_argument("--height", type=int, default=0, help="with --device: capture height, px")
    b = p.add_argument_group("board")
    b.add_argument(
        "--squares", type=int, nargs=2, metavar=("X", "Y"), required=True, help="squares along x, y"
    )
    b.add_argument("--square-size", type=float, required=True, help="side of a square as printed, m")
    b.add_argument("--marker-size", type=float, required=True, help="side of a marker as printed, m")
    b.add_argument("--dictionary", default="DICT_5X5_100", help="ArUco dictionary (default DICT_5X5_100)")
    b.add_argument("--legacy-pattern", action="store_true", help="board made by OpenCV < 4.6")
    b.add_argument("--board-image", help="write the printable board to this PNG")
    b.add_argument("--dpi", type=float, default=300.0, help="resolution of --board-image (default 300)")
    c = p.add_argument_group("calibration")
    c.add_argument("--out", help="camera calibration YAML to write")
    c.add_argument(
        "--model", default="plumb_bob", choices=("plumb_bob", "rational_polynomial"), help="distortion model"
    )
    c.add_argument("--fix-k3", action="store_true", help="keep k3 = 0 (lenses with little distortion)")
    c.add_argument("--zero-tangent", action="store_true", help="keep p1 = p2 = 0")
    c.add_argument("--camera-name", default="overhead", help="camera_name in the file (default overhead)")
    c.add_argument("--min-views", type=int, help="fewest usable views (default 10)")
    c.add_argument(
        "--max-rms", type=float, help="refuse an RMS reprojection error above this, px (default 1.0)"
    )
    c.add_argument("--settings", help="settings YAML; its 'intrinsics' section sets the thresholds")
    c.add_argument("--quiet", action="store_true", help="no per-view lines in the report")
    return p


def _settings(args: argparse.Namespace) -> IntrinsicsSettings:
    s = load_settings(args.settings).intrinsics if args.settings else IntrinsicsSettings()
    over: dict[str, Any] = {}
    if args.min_views is not None:
        over["min_views"] = args.min_views
    if args.max_rms is not None:
        over["max_rms_px"] = args.max_rms
    if not over:
        return s
    try:
        return replace(s, **over)
    except ConfigError as ex:
        raise ConfigError(f"{ex} (--min-views / --max-rms)") from None


def detect_files(
    files: list[Path], detector: ViewDetector
) -> tuple[list[CharucoView], tuple[int, int] | None]:
    """ChArUco corners of every file; unreadable files and images of another size are unusable views.

    Returns the views and the image size (of the first readable image), or None if none was readable.
    """
    views: list[CharucoView] = []
    size: tuple[int, int] | None = None
    for f in files:
        try:
            img = read_image(f)
        except ImageError as ex:
            views.append(CharucoView.unusable(f.name, str(ex)))
            continue
        h, w = img.shape[:2]
        if size is None:
            size = (w, h)
        elif (w, h) != size:
            views.append(
                CharucoView.unusable(f.name, f"image is {w}x{h} px, the first one {size[0]}x{size[1]} px")
            )
            continue
        views.append(detector.detect(to_gray(img), f.name))
    return views, size


def _try_other_layout(
    spec: BoardSpec, views: list[CharucoView], files: list[Path], s: IntrinsicsSettings
) -> tuple[BoardSpec, list[CharucoView]]:
    """With an even number of rows, OpenCV's layouts before and after 4.6 differ: markers are found but
    no corners. If most views look like that, try the other layout and keep it if it finds more."""
    stuck = sum(1 for v in views if v.reason is not None and v.reason.endswith("markers but no corners"))
    if spec.squares_y % 2 or stuck < max(1, len(views) // 2):
        return spec, views
    other = replace(spec, legacy_pattern=not spec.legacy_pattern)
    views2, _ = detect_files(files, ViewDetector(other, s))
    if sum(v.usable for v in views2) <= sum(v.usable for v in views):
        return spec, views
    flag = "--legacy-pattern" if other.legacy_pattern else "no --legacy-pattern"
    print(
        f"note: the views show OpenCV's {'legacy (before 4.6)' if other.legacy_pattern else 'current'} board "
        f"layout, not the one asked for; using it (give {flag} next time)"
    )
    return other, views2


def write_outcome(outcome: CalibrationOutcome, out: str | None, camera_name: str) -> None:
    """Write the accepted calibration to ``out`` (nothing when ``out`` is None)."""
    if out is None or outcome.result is None:
        return
    when = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
    header = outcome_header(outcome, PROG, when)
    save_camera(
        out, outcome.result.camera, header, np.asarray(outcome.result.new_camera_matrix).reshape(3, 3)
    )


# -- live capture ---------------------------------------------------------------------------------------


class Capture(Protocol):
    """The part of ``cv2.VideoCapture`` used (tests pass a fake)."""

    def isOpened(self) -> bool: ...  # OpenCV's spelling

    def read(self) -> tuple[bool, Any]: ...

    def release(self) -> None: ...


class _Keys:
    """Single key presses: from the OpenCV window if there is one, else from a terminal (cbreak mode)."""

    def __init__(self, window: bool, stdin: Any) -> None:
        self.window = window
        self.stdin = stdin
        self._restore: Callable[[], None] | None = None
        if not window and stdin is not None and hasattr(stdin, "isatty") and stdin.isatty():
            try:
                import termios
                import tty

                fd = stdin.fileno()
                old = termios.tcgetattr(fd)
                tty.setcbreak(fd)
                self._restore = lambda: termios.tcsetattr(fd, termios.TCSADRAIN, old)
            except (ImportError, OSError):
                self._restore = None

    def poll(self) -> str:
        if self.window:
            k = cv2.waitKey(1) & 0xFF
            return chr(k) if k != 0xFF else ""
        if self._restore is None:
            return ""
        r, _, _ = select.select([self.stdin], [], [], 0.0)
        return os.read(self.stdin.fileno(), 1).decode(errors="ignore") if r else ""

    def close(self) -> None:
        if self._restore is not None:
            self._restore()
        if self.window:
            with contextlib.suppress(cv2.error):
                cv2.destroyAllWindows()


def _gui_available() -> bool:
    """An OpenCV window can be opened (a GUI build of OpenCV and a display)."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return False  # a GUI build would abort the process without a display
    try:
        cv2.namedWindow(PROG, cv2.WINDOW_NORMAL)
    except cv2.error:
        return False
    return True


def _novel(view: CharucoView, saved: list[CharucoView], min_px: float) -> bool:
    """True if the board moved at least ``min_px`` (median over shared corners) from every saved view."""
    for s in saved:
        common, ia, ib = np.intersect1d(view.ids, s.ids, return_indices=True)
        if len(common) < 0.5 * min(len(view.ids), len(s.ids)):
            continue
        d = np.linalg.norm(view.corners_px[ia] - s.corners_px[ib], axis=1)
        if float(np.median(d)) < min_px:
            return False
    return True


def coverage_enough(views: list[CharucoView], size: tuple[int, int], s: IntrinsicsSettings) -> bool:
    """Whether the saved views meet ``min_views``, the corner zones and ``target_coverage``."""
    cov = measure_coverage(views, size[0], size[1], s)
    return (
        sum(v.usable for v in views) >= s.min_views
        and not cov.missing_zones(s.min_corner_zone_points)
        and cov.fraction >= s.target_coverage
    )


def _draw(
    frame: NDArray[np.uint8],
    view: CharucoView,
    saved: list[CharucoView],
    size: tuple[int, int],
    s: IntrinsicsSettings,
) -> NDArray[np.uint8]:
    img = frame if frame.ndim == 3 else cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
    img = img.copy()
    cov = measure_coverage(saved, size[0], size[1], s)
    rows, cols = cov.counts.shape
    overlay = img.copy()
    for r in range(rows):
        for c in range(cols):
            if cov.counts[r, c]:
                x0, y0 = c * size[0] // cols, r * size[1] // rows
                x1, y1 = (c + 1) * size[0] // cols, (r + 1) * size[1] // rows
                cv2.rectangle(overlay, (x0, y0), (x1, y1), (0, 160, 0), -1)
    img = cv2.addWeighted(overlay, 0.3, img, 0.7, 0)
    for p in view.corners_px:
        cv2.circle(img, (round(p[0]), round(p[1])), 4, (0, 0, 255) if not view.usable else (0, 255, 255), -1)
    return np.asarray(img, dtype=np.uint8)


def capture_views(
    capture: Capture,
    detector: ViewDetector,
    save_dir: Path,
    every: int = 0,
    *,
    window: bool = False,
    stdin: Any = None,
    out: Any = None,
    max_frames: int = 0,
) -> list[Path]:
    """Save views of the board from a live camera until the coverage is enough (or ``q``).

    Parameters
    ----------
    capture : Capture
        An opened ``cv2.VideoCapture`` (or a fake).
    detector : ViewDetector
    save_dir : Path
        Views are written as ``view_NNN.png``.
    every : int
        Save every ``every``-th frame whose view is usable and new (0: only on a key).
    window : bool
        Show the frames in an OpenCV window (keys from it); else keys come from ``stdin`` if a terminal.
    max_frames : int
        Stop after this many frames (0: no limit).

    Returns
    -------
    list of Path
        The files saved.

    Raises
    ------
    CameraError
        If the camera stops delivering frames before any view is saved.
    """
    from ..exceptions import CameraError

    s = detector.settings
    out = out or sys.stdout
    try:
        save_dir.mkdir(parents=True, exist_ok=True)
    except OSError as ex:
        raise OutputError(f"cannot create {save_dir}: {ex.strerror or ex}") from None
    saved: list[CharucoView] = []
    files: list[Path] = []
    size: tuple[int, int] | None = None
    keys = _Keys(window, stdin)
    frame_no = 0
    last_line = 0.0
    print(
        "SPACE or s: save this view, q: stop"
        + (f"; a view in a new place is saved every {every} frames" if every else ""),
        file=out,
    )
    try:
        while True:
            ok, frame = capture.read()
            if not ok or frame is None:
                if files:
                    print("camera stopped delivering frames; calibrating from the views saved", file=out)
                    break
                raise CameraError("the camera stopped delivering frames before a view was saved")
            frame = np.asarray(frame, dtype=np.uint8)
            frame_no += 1
            h, w = frame.shape[:2]
            size = size or (w, h)
            view = detector.detect(to_gray(frame), f"view_{len(files):03d}.png")
            key = keys.poll()
            want = key in (" ", "s") or (
                every > 0 and frame_no % every == 0 and view.usable and _novel(view, saved, s.novelty_px)
            )
            if want and view.usable:
                path = save_dir / f"view_{len(files):03d}.png"
                write_image(path, frame)
                files.append(path)
                saved.append(view)
            elif key in (" ", "s"):
                print(f"not saved: {view.reason}", file=out)
            if window:
                cv2.imshow(PROG, _draw(frame, view, saved, size, s))
            now = time.monotonic()
            if want or now - last_line > 1.0:
                last_line = now
                cov = measure_coverage(saved, size[0], size[1], s)
                zones = " ".join(z if n >= s.min_corner_zone_points else "-" for z, n in cov.zone_points)
                print(
                    f"views {len(files)}/{s.min_views}  grid {100 * cov.fraction:.0f} % "
                    f"(target {100 * s.target_coverage:.0f} %)  corner zones: {zones}  "
                    f"this frame: {len(view.ids)} corners"
                    + (f" -> saved {files[-1].name}" if want and view.usable else ""),
                    file=out,
                )
            if coverage_enough(saved, size, s):
                print("coverage is enough", file=out)
                break
            if key == "q" or (max_frames and frame_no >= max_frames):
                break
    finally:
        keys.close()
    return files


def _open_device(target: str, width: int, height: int) -> Any:
    from ..exceptions import CameraError

    dev: int | str = int(target) if target.isdigit() else target
    cap = cv2.VideoCapture(dev)
    if not cap.isOpened():
        raise CameraError(f"cannot open camera {target!r}")
    if width > 0 and height > 0:
        cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
    return cap


@contextlib.contextmanager
def _released(cap: Any) -> Iterator[Any]:
    try:
        yield cap
    finally:
        cap.release()


def run(args: argparse.Namespace, opener: Callable[[str, int, int], Any] = _open_device) -> int:
    spec = BoardSpec(
        args.squares[0], args.squares[1], args.square_size, args.marker_size, args.dictionary.upper(),
        args.legacy_pattern,
    )  # fmt: skip
    if args.board_image:
        img, caption = board_image(spec, args.dpi)
        data = png_bytes_with_dpi(img, args.dpi)
        path = Path(args.board_image)
        if path.suffix.lower() != ".png":
            raise ConfigError(f"--board-image must be a .png file, got {path.name!r}")
        try:
            path.write_bytes(data)
        except OSError as ex:
            raise OutputError(f"cannot write {path}: {ex.strerror or ex}") from None
        print(f"wrote {path} ({img.shape[1]}x{img.shape[0]} px at {args.dpi:g} dpi):")
        for line in caption.splitlines():
            print(f"  {line}")
    if args.images is None and args.device is None:
        if args.board_image:
            return 0
        raise ConfigError("give --images or --device (views to calibrate from), or --board-image")
    if args.images is not None and args.device is not None:
        raise ConfigError("give either --images or --device, not both")
    if args.out is None:
        raise ConfigError("--out (the camera calibration YAML to write) is required to calibrate")
    check_writable(args.out)
    s = _settings(args)
    detector = ViewDetector(spec, s)
    if args.device is not None:
        if args.every < 0:
            raise ConfigError(f"--every must be >= 0, got {args.every}")
        save_dir = Path(args.save_dir or "calib_views")
        window = _gui_available()
        if not window and args.every == 0 and not sys.stdin.isatty():
            raise ConfigError(
                "--device without an OpenCV window or a terminal for keys needs --every K "
                "(save every K-th frame)"
            )
        with _released(opener(args.device, args.width, args.height)) as cap:
            files = capture_views(cap, detector, save_dir, args.every, window=window, stdin=sys.stdin)
        print(f"saved {len(files)} views in {save_dir}/")
    else:
        files = expand_images(args.images)
    views, size = detect_files(files, detector)
    if size is None:
        raise ImageError(f"none of the {len(files)} files of {args.images!r} is a readable image")
    spec, views = _try_other_layout(spec, views, files, s)
    outcome = run_intrinsic_calibration(
        views, size[0], size[1], spec, args.model, settings=s, fix_k3=args.fix_k3,
        zero_tangent=args.zero_tangent, camera_name=args.camera_name,
    )  # fmt: skip
    print(format_report(outcome, per_view=not args.quiet))
    if not outcome.accepted:
        raise IntrinsicsError("calibration refused: " + "; ".join(outcome.refusals))
    write_outcome(outcome, args.out, args.camera_name)
    print(f"wrote {args.out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``overhead-calibrate-intrinsics``; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        return run(args)
    except TrackerError as ex:
        print(f"{PROG}: error: {ex}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
