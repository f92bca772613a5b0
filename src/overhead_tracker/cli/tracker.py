"""``overhead-tracker``: the tracker, offline on an image folder or live as a ROS 2 node.

Offline (no ROS needed)::

    overhead-tracker --offline --images 'DIR/*.png' --camera CAMERA.yaml --arena ARENA.yaml \\
        --robots ROBOTS.yaml [--calibration CAL.yaml] [--settings S.yaml] [--track-windows] --out POSES.jsonl

writes one JSON line per frame (see :mod:`overhead_tracker.offline`).

Live (an rclpy node, parameters in :class:`overhead_tracker.live_config.LiveConfig`)::

    overhead-tracker --ros-args -p source:=synthetic -p "robots:=[jetbot1, jetbot2]" -r __ns:=/lab
    overhead-tracker --ros-args --params-file tracker.yaml

Built like ros2/examples ``executors/composed.py``: the node spins in a ``MultiThreadedExecutor``, and
``rclpy.try_shutdown()`` runs in ``finally``. rclpy is imported only in live mode.

Entry point: :func:`main`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .._validate import check_writable
from ..exceptions import OutputError, TrackerError
from ..inputs import load_inputs
from ..offline import track_files
from ..sources import expand_images

PROG = "overhead-tracker"


def _offline_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG, description="Track robots in an image folder (offline) or run the node."
    )
    p.add_argument("--offline", action="store_true", required=True, help="track an image folder, no ROS")
    p.add_argument("--images", required=True, help="glob pattern (quote it) or directory of frames")
    p.add_argument("--camera", required=True, help="ROS camera calibration YAML")
    p.add_argument("--arena", required=True, help="arena.yaml")
    p.add_argument("--robots", required=True, help="robots.yaml")
    p.add_argument(
        "--calibration", help="CAL.yaml camera pose (default: solve it from each frame's floor markers)"
    )
    p.add_argument("--settings", help="optional settings YAML")
    p.add_argument(
        "--track-windows", action="store_true", help="frames are a sequence: search near the last poses"
    )
    p.add_argument("--out", required=True, help="JSON lines output")
    return p


def offline_main(argv: list[str]) -> int:
    args = _offline_parser().parse_args(argv)
    try:
        check_writable(args.out, "--out")
        inputs = load_inputs(args.camera, args.arena, args.robots, args.calibration, args.settings)
        files = expand_images(args.images)
        n = missing = errors = 0
        out = Path(args.out)
        try:
            fh = out.open("w")
        except OSError as ex:
            raise OutputError(f"cannot write {out}: {ex.strerror or ex}") from None
        with fh:
            for _, rec in track_files(files, inputs, args.track_windows):
                fh.write(json.dumps(rec) + "\n")
                n += 1
                missing += len(rec["missing"])
                errors += "error" in rec
        print(f"{n} frames, {missing} missing robot poses, {errors} unreadable frames -> {out}")
        return 0
    except TrackerError as ex:
        print(f"{PROG}: error: {ex}", file=sys.stderr)
        return 2
    except OSError as ex:
        print(f"{PROG}: error: {ex.filename or args.out}: {ex.strerror or ex}", file=sys.stderr)
        return 2


def live_main(argv: list[str]) -> int:
    """Run the node until shutdown (Ctrl-C, SIGTERM or an external ``rclpy.shutdown``)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
    from rclpy.utilities import remove_ros_args

    rest = remove_ros_args(args=[PROG, *argv])[1:]
    if rest:
        if rest[0] in ("-h", "--help"):
            print(__doc__)
            return 0
        print(
            f"{PROG}: error: unexpected arguments {rest}; give node parameters after --ros-args",
            file=sys.stderr,
        )
        return 2

    from ..node import TrackerNode

    rclpy.init(args=[PROG, *argv])
    try:
        node = TrackerNode()
        executor = MultiThreadedExecutor()
        executor.add_node(node)
        try:
            executor.spin()
        finally:
            executor.shutdown()
            node.destroy_node()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except TrackerError as ex:
        print(f"{PROG}: error: {ex}", file=sys.stderr)
        return 2
    finally:
        rclpy.try_shutdown()
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``overhead-tracker``; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    own = argv[: argv.index("--ros-args")] if "--ros-args" in argv else argv
    if "--offline" in own:
        return offline_main(own)
    return live_main(argv)


if __name__ == "__main__":
    sys.exit(main())
