"""The live web view's Foxglove side (imports ``foxglove``, the ``webview`` extra; no ROS).

A :class:`SceneServer` runs a Foxglove WebSocket server (``foxglove-sdk``, its own
:class:`foxglove.Context`, so several servers can live in one process) with two channels:

=======================  ====================================  ===============================================
channel                  schema (encoding)                     content
=======================  ====================================  ===============================================
``/formation/scene``     ``foxglove.SceneUpdate`` (protobuf)   arena, obstacles, goal slots, plans, robots,
                                                               status text (``scene.scene_entities``)
``/formation/status``    schemaless JSON                       the planner's last ``/formation/status`` object
=======================  ====================================  ===============================================

:func:`to_scene_update` converts plain :class:`~formation_planner.scene.Entity` values (and the ids to
delete) into a ``foxglove.messages.SceneUpdate``. The Foxglove app (app.foxglove.dev in a browser, or
the desktop app) opens ``ws://HOST:PORT`` with "Open connection" > "Foxglove WebSocket"; its 3D panel
shows ``/formation/scene`` (display frame ``world``).

Entry points: :class:`SceneServer`, :func:`to_scene_update`, :data:`SCENE_CHANNEL`,
:data:`STATUS_CHANNEL`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

from .exceptions import FormationError
from .scene import Colour, Entity

#: Channel names of the web view.
SCENE_CHANNEL = "/formation/scene"
STATUS_CHANNEL = "/formation/status"
#: Default WebSocket port (Foxglove's).
DEFAULT_PORT = 8765


class WebViewError(FormationError):
    """The web view cannot start (the SDK is missing, the port is taken, a bad host)."""


def _fg() -> Any:
    try:
        import foxglove
    except ImportError as ex:  # pragma: no cover - depends on the install
        raise WebViewError(
            f"the web view needs the foxglove-sdk package (pip install -e '.[webview]'): {ex}"
        ) from None
    return foxglove


def _quat_yaw(yaw: float) -> tuple[float, float, float, float]:
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def to_scene_update(
    entities: Sequence[Entity], deletions: Sequence[tuple[str, int]] = (), frame_id: str = "world"
) -> Any:
    """A ``foxglove.messages.SceneUpdate``: delete ``deletions`` (``(id, stamp ns)``: Foxglove deletes
    only matching entities stamped earlier than the deletion's stamp), then add or replace ``entities``
    (Foxglove applies the deletions of an update first)."""
    from foxglove.messages import (
        ArrowPrimitive,
        Color,
        CylinderPrimitive,
        KeyValuePair,
        LinePrimitive,
        LinePrimitiveLineType,
        Point3,
        Pose,
        Quaternion,
        SceneEntity,
        SceneEntityDeletion,
        SceneEntityDeletionType,
        SceneUpdate,
        TextPrimitive,
        Timestamp,
        Vector3,
    )

    def colour(c: Colour) -> Any:
        return Color(r=float(c[0]), g=float(c[1]), b=float(c[2]), a=float(c[3]))

    def pose(p: Sequence[float], yaw: float = 0.0) -> Any:
        qx, qy, qz, qw = _quat_yaw(yaw)
        return Pose(
            position=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
            orientation=Quaternion(x=qx, y=qy, z=qz, w=qw),
        )

    def stamp(ns: int) -> Any:
        return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)

    kinds = {
        "strip": LinePrimitiveLineType.LineStrip,
        "loop": LinePrimitiveLineType.LineLoop,
        "list": LinePrimitiveLineType.LineList,
    }
    out = []
    for e in entities:
        out.append(
            SceneEntity(
                timestamp=stamp(e.stamp_ns),
                frame_id=frame_id,
                id=e.entity_id,
                metadata=[KeyValuePair(key=k, value=v) for k, v in e.metadata],
                lines=[
                    LinePrimitive(
                        type=kinds[ln.kind],
                        pose=pose((0.0, 0.0, 0.0)),
                        thickness=float(ln.thickness_m),
                        points=[Point3(x=float(x), y=float(y), z=float(z)) for x, y, z in ln.points],
                        color=colour(ln.colour),
                    )
                    for ln in e.lines
                ],
                cylinders=[
                    CylinderPrimitive(
                        pose=pose(c.centre),
                        size=Vector3(x=float(c.diameter_m), y=float(c.diameter_m), z=float(c.height_m)),
                        bottom_scale=1.0,
                        top_scale=1.0,
                        color=colour(c.colour),
                    )
                    for c in e.cylinders
                ],
                arrows=[
                    ArrowPrimitive(
                        pose=pose(a.position, a.yaw_rad),
                        shaft_length=0.7 * float(a.length_m),
                        shaft_diameter=0.5 * float(a.diameter_m),
                        head_length=0.3 * float(a.length_m),
                        head_diameter=float(a.diameter_m),
                        color=colour(a.colour),
                    )
                    for a in e.arrows
                ],
                texts=[
                    TextPrimitive(
                        pose=pose(t.position),
                        billboard=True,
                        font_size=float(t.font_px),
                        scale_invariant=True,
                        color=colour(t.colour),
                        text=t.text,
                    )
                    for t in e.texts
                ],
            )
        )
    dels = [
        SceneEntityDeletion(type=SceneEntityDeletionType.MatchingId, id=i, timestamp=stamp(ns))
        for i, ns in deletions
    ]
    return SceneUpdate(deletions=dels, entities=out)


class SceneServer:
    """A Foxglove WebSocket server with the scene and status channels.

    Parameters
    ----------
    host : str
        Address to listen on (``0.0.0.0``: every interface, so browsers on other machines reach it).
    port : int
        TCP port (0: any free port; :attr:`port` says which).
    name : str
        Server name shown by the Foxglove app.

    Raises
    ------
    WebViewError
        When the SDK is missing or the server cannot listen (port in use, bad address).
    """

    def __init__(
        self, host: str = "0.0.0.0", port: int = DEFAULT_PORT, name: str = "formation-webview"
    ) -> None:
        fg = _fg()
        from foxglove.channels import SceneUpdateChannel

        self._ctx = fg.Context()
        try:
            self._server = fg.start_server(name=name, host=host, port=int(port), context=self._ctx)
        except (RuntimeError, OSError, ValueError) as ex:
            raise WebViewError(f"cannot listen on {host}:{port}: {ex}") from None
        self._scene = SceneUpdateChannel(SCENE_CHANNEL, context=self._ctx)
        self._status = fg.Channel(STATUS_CHANNEL, message_encoding="json", context=self._ctx)
        self._ids: dict[str, int] = {}  # entity id -> its stamp (ns) in the last update
        self.host = host
        self.updates = 0

    @property
    def port(self) -> int:
        return int(self._server.port)

    def url(self) -> str:
        """``ws://HOST:PORT`` (``0.0.0.0`` shown as ``localhost``)."""
        host = "localhost" if self.host in ("0.0.0.0", "::") else self.host
        return f"ws://{host}:{self.port}"

    def app_url(self) -> str | None:
        """The Foxglove web app's address that opens this server (the SDK's link)."""
        return self._server.app_url()

    def publish(
        self, entities: Sequence[Entity], log_time_ns: int, status: Mapping[str, Any] | None = None
    ) -> int:
        """Send one scene update (entities gone since the last one are deleted) and the status.

        Returns the number of entities deleted.
        """
        now = {e.entity_id: e.stamp_ns for e in entities}
        # stamped after both the update and the entity's last stamp: Foxglove deletes only entities
        # stamped earlier than the deletion
        gone = [(i, max(int(log_time_ns), self._ids[i] + 1)) for i in sorted(set(self._ids) - set(now))]
        self._scene.log(to_scene_update(entities, gone), log_time=int(log_time_ns))
        self._ids = now
        if status is not None:
            self._status.log(json.dumps(dict(status)).encode(), log_time=int(log_time_ns))
        self.updates += 1
        return len(gone)

    def stop(self) -> None:
        self._server.stop()
