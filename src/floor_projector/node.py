"""``formation-projector``: draws the world on the floor through a projector (ROS 2 node).

Usage::

    formation-projector --ros-args -p homography_file:=config/projector/PROJECTOR.yaml
    formation-projector --ros-args -p homography_file:=PROJECTOR.yaml -p display:=1
    formation-projector --ros-args -p homography_file:=P.yaml -p headless_dir:=/tmp/f -p max_frames:=20

It subscribes to the stack's topics (:class:`formation_planner.ros.world_feed.WorldFeed`: the planner's
``/formation/markers`` for the arena, obstacles and goal slots, the ``obstacle_topics`` given for live
and moving obstacles, ``/<id>/plan`` and ``/<id>/pose`` of every robot ``/formation/status`` names)
and ``rate_hz`` times a second draws the floor (:func:`floor_projector.draw.render_floor`: obstacles,
goal slots, plans, black discs over the robots) through the floor -> projector homography of
``homography_file`` (``formation-projector-calibrate``), full screen on ``display`` (pygame), or, with
``headless_dir``, into PNG files ``frame_000001.png``... there (no window, no pygame; ``max_frames`` > 0
stops the node after that many).

Exit status 2 (one line) for a bad or missing homography file, a display that cannot be opened or
does not have the projector's size, or a bad parameter.

Entry point: :func:`main`.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
from rclpy.node import Node
from rclpy.parameter import Parameter

from formation_msgs_py.runtime import declare_settings
from formation_planner.ros.world_feed import FeedSettings, WorldFeed

from .draw import FloorStyle, render_floor
from .exceptions import ProjectorConfigError, ProjectorError
from .homography import load_homography

PROG = "formation-projector"
NODE_NAME = "formation_projector"


@dataclass(frozen=True)
class ProjectorNodeSettings(FeedSettings):
    """Parameters of ``formation-projector`` (and those of :class:`FeedSettings`).

    Attributes
    ----------
    homography_file : str
        ``PROJECTOR.yaml`` written by ``formation-projector-calibrate solve`` (required).
    headless_dir : str or None
        Write frames as PNG files into this directory instead of showing them (created if missing);
        unset: full screen.
    max_frames : int
        Headless: stop after this many frames (0: never).
    rate_hz : float
        Frames per second, Hz.
    display : int
        Which display the full-screen window opens on (0: the first).
    mask_robots : bool
        Black discs over the robots (the projector must not light their markers).
    """

    homography_file: str | None = None
    headless_dir: str | None = None
    max_frames: int = field(default=0, metadata={"ge": 0})
    rate_hz: float = field(default=20.0, metadata={"gt": 0.0, "le": 120.0})
    display: int = field(default=0, metadata={"ge": 0})
    mask_robots: bool = True


class ProjectorNode(Node):
    """The floor projector (see the module docstring)."""

    def __init__(
        self, namespace: str = "", parameter_overrides: list[Parameter] | None = None, **kwargs: Any
    ) -> None:
        super().__init__(NODE_NAME, namespace=namespace, parameter_overrides=parameter_overrides, **kwargs)
        self.settings: ProjectorNodeSettings = declare_settings(self, ProjectorNodeSettings, NODE_NAME)
        s = self.settings
        if not s.homography_file:
            raise ProjectorConfigError(
                "parameter homography_file is required (PROJECTOR.yaml from formation-projector-calibrate)"
            )
        self.homography = load_homography(s.homography_file)
        self.style = FloorStyle(mask_robots=s.mask_robots)
        self.out_dir: Path | None = None
        self.window: Any = None
        if s.headless_dir:
            self.out_dir = Path(s.headless_dir)
            try:
                self.out_dir.mkdir(parents=True, exist_ok=True)
            except OSError as ex:
                raise ProjectorConfigError(
                    f"headless_dir: cannot create {self.out_dir}: {ex.strerror or ex}"
                ) from None
        else:  # checked now (exit 2 when wrong); opened on the executor thread, which draws
            from .display import check_display

            check_display(self.homography.width_px, self.homography.height_px, s.display)
        self.feed = WorldFeed(self, s)
        self.frames = 0
        self.done = False
        self._timer = self.create_timer(1.0 / s.rate_hz, self._on_timer)
        where = f"PNG frames in {self.out_dir}" if self.out_dir else f"full screen on display {s.display}"
        self.get_logger().info(
            f"projecting {self.homography.width_px}x{self.homography.height_px} px "
            f"at {s.rate_hz:g} Hz: {where}"
        )

    def _on_timer(self) -> None:
        if self.done:
            return
        frame = render_floor(self.feed.snapshot(), self.homography, self.style)
        self.frames += 1
        if self.out_dir is not None:
            path = self.out_dir / f"frame_{self.frames:06d}.png"
            if not cv2.imwrite(str(path), frame.image):
                self.get_logger().error(f"cannot write {path}; stopping")
                self.done = True
            if 0 < self.settings.max_frames <= self.frames:
                self.done = True
        else:
            if self.window is None:
                from .display import FullScreen

                try:
                    self.window = FullScreen(
                        self.homography.width_px, self.homography.height_px, self.settings.display
                    )
                except ProjectorError as ex:
                    self.get_logger().error(f"{ex}; stopping")
                    self.done = True
                    return
            self.window.show(frame.image)
            self.done = bool(self.window.closed)
        if frame.skipped:
            self.get_logger().warning(
                f"{frame.skipped} shape(s) lie beyond the projector's horizon and are not drawn",
                throttle_duration_sec=10.0,
            )

    def on_shutdown(self) -> None:
        """Stop drawing and close the window (idempotent)."""
        self._timer.cancel()
        if self.window is not None:
            self.window.close()
            self.window = None

    def destroy_node(self) -> None:
        self.on_shutdown()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``formation-projector``; returns the exit status (2 for bad input)."""
    from formation_msgs_py.runtime import node_main

    return node_main(PROG, __doc__, lambda: [ProjectorNode()], argv, errors=(ProjectorError,))


if __name__ == "__main__":
    sys.exit(main())
