"""``formation-webview``: the stack live in a browser (Foxglove), without ROS on the viewer's machine.

Usage::

    formation-webview
    formation-webview --ros-args --params-file config/ros/webview.yaml
    formation-webview --ros-args -p port:=8765 -p rate_hz:=20.0 -p obstacle_topics:=[/formation/obstacles]

A bridge process: it subscribes to the stack's topics (:class:`~formation_planner.ros.world_feed.WorldFeed`:
``/formation/status``, ``/formation/markers``, the obstacle topics given, ``/<id>/pose`` and
``/<id>/plan`` of every robot the status names) and, ``rate_hz`` times a second, sends the scene
(:func:`formation_planner.scene.scene_entities`: arena, obstacles, goal slots, plans, robots labelled
with their ids, the status line) as one ``foxglove.SceneUpdate`` on ``/formation/scene``, and the
planner's status JSON on ``/formation/status``, over the Foxglove WebSocket protocol
(:class:`formation_planner.webview.SceneServer`, ``foxglove-sdk``) at ``ws://HOST:port``.

In the Foxglove app (app.foxglove.dev in Chrome/Edge/Firefox, or the desktop app): "Open connection"
> "Foxglove WebSocket" > ``ws://BASE-STATION:8765`` > Open; add a 3D panel (display frame
``world``, topic ``/formation/scene`` on) and a Raw Messages panel on ``/formation/status``. See
``docs/webview.md``.

Parameters: :class:`WebViewSettings`. Exit status 2 (one line) when the port is taken or a parameter
is bad.

Entry point: :func:`main`.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter

from formation_msgs_py.runtime import declare_settings

from ..scene import SceneStyle, scene_entities
from ..webview import DEFAULT_PORT, SceneServer, WebViewError
from .world_feed import FeedSettings, WorldFeed

PROG = "formation-webview"
NODE_NAME = "formation_webview"


@dataclass(frozen=True)
class WebViewSettings(FeedSettings):
    """Parameters of ``formation-webview`` (and those of :class:`FeedSettings`).

    Attributes
    ----------
    host : str
        Address the WebSocket server listens on (``0.0.0.0``: every interface; ``127.0.0.1``: this
        machine only).
    port : int
        TCP port (0: any free port, logged).
    rate_hz : float
        Scene updates per second (every update carries the whole scene), Hz.
    """

    host: str = "0.0.0.0"
    port: int = field(default=DEFAULT_PORT, metadata={"ge": 0, "le": 65535})
    rate_hz: float = field(default=20.0, metadata={"gt": 0.0, "le": 100.0})


class WebViewNode(Node):
    """The web-view bridge (see the module docstring).

    Parameters
    ----------
    namespace : str
        Node namespace (the stack's topics are resolved in it).
    parameter_overrides : list of rclpy Parameter, optional
        Parameter values (tests); otherwise ``--ros-args -p`` / ``--params-file``.
    """

    def __init__(
        self, namespace: str = "", parameter_overrides: list[Parameter] | None = None, **kwargs: Any
    ) -> None:
        super().__init__(NODE_NAME, namespace=namespace, parameter_overrides=parameter_overrides, **kwargs)
        self.settings: WebViewSettings = declare_settings(self, WebViewSettings, NODE_NAME)
        s = self.settings
        self.feed = WorldFeed(self, s)
        self.style = SceneStyle()
        self.server = SceneServer(s.host, s.port)
        self._stopped = False
        self.tick_ms: list[float] = []  # time to build and send each update (last 1000)
        self._timer = self.create_timer(1.0 / s.rate_hz, self._on_timer)
        self.get_logger().info(
            f"Foxglove WebSocket server on {s.host}:{self.server.port}, {s.rate_hz:g} Hz; "
            f"in the Foxglove app open a Foxglove WebSocket connection to "
            f"ws://<this machine>:{self.server.port} "
            f"(here: {self.server.url()})"
        )

    def _on_timer(self) -> None:
        t0 = time.perf_counter()
        world = self.feed.snapshot()
        entities = scene_entities(world, self.style)
        self.server.publish(entities, int(world.stamp_s * 1e9), world.status)
        self.tick_ms.append(1e3 * (time.perf_counter() - t0))
        del self.tick_ms[:-1000]

    def on_shutdown(self) -> None:
        """Stop the updates and the server (idempotent)."""
        self._timer.cancel()
        if not self._stopped:
            self._stopped = True
            self.server.stop()

    def destroy_node(self) -> None:
        self.on_shutdown()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``formation-webview``; returns the exit status (2 for bad parameters or port)."""
    from formation_msgs_py.runtime import node_main

    return node_main(PROG, __doc__, lambda: [WebViewNode()], argv, errors=(WebViewError, ImportError))


if __name__ == "__main__":
    sys.exit(main())
