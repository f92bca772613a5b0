"""``formation-webview-probe [URL]``: a Foxglove WebSocket client that checks a running web view.

Usage::

    formation-webview-probe                       # ws://localhost:8765, 5 s
    formation-webview-probe ws://base-station:8765 --seconds 10 --json out.json

It speaks the Foxglove WebSocket protocol as the Foxglove app does (subprotocol
``foxglove.sdk.v1`` or ``foxglove.websocket.v1``): reads ``serverInfo`` and ``advertise``, subscribes
to ``/formation/scene`` (and ``/formation/status``), decodes every ``SceneUpdate`` with the protobuf
schema the server advertised, and prints the update rate, the latency of the robots' poses (arrival
minus the pose's stamp: capture to browser, on one clock) and of the updates (arrival minus the
server's log time), and the entities of the last update (robots with their positions).

Needs ``websockets`` and ``protobuf`` (the ``webview`` extra). Exit status: 0 when updates arrived,
1 when none did in the time given, 2 for bad arguments or no server at URL.

Entry points: :func:`collect` (async; used by the tests and the benchmark), :func:`summarise`,
:func:`main`.
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import json
import struct
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from .webview import SCENE_CHANNEL, STATUS_CHANNEL

PROG = "formation-webview-probe"
SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
#: Binary opcode of a server message on a subscription (Foxglove WebSocket protocol).
MESSAGE_DATA = 0x01


@dataclass
class Received:
    """What a probe saw.

    Attributes
    ----------
    server_info : dict
    channels : dict topic -> advertised channel (dict)
    scenes : list of (arrival ns, log time ns, decoded SceneUpdate as a dict)
        Arrival on this machine's ``time.time_ns()`` clock.
    statuses : list of (arrival ns, status dict)
    """

    server_info: dict[str, Any] = field(default_factory=dict)
    channels: dict[str, dict[str, Any]] = field(default_factory=dict)
    scenes: list[tuple[int, int, dict[str, Any]]] = field(default_factory=list)
    statuses: list[tuple[int, dict[str, Any]]] = field(default_factory=list)


def protobuf_decoder(channel: dict[str, Any]) -> Any:
    """A function bytes -> dict for an advertised protobuf channel (schema: a base64 FileDescriptorSet)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, json_format, message_factory

    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    desc = pool.FindMessageTypeByName(channel["schemaName"])
    cls = message_factory.GetMessageClass(desc)

    def decode(data: bytes) -> dict[str, Any]:
        msg = cls.FromString(data)
        return dict(json_format.MessageToDict(msg, preserving_proto_field_name=True))

    return decode


async def collect(
    url: str, seconds: float = 5.0, min_scenes: int = 0, connect_timeout_s: float = 5.0
) -> Received:
    """Connect to ``url``, subscribe to the scene and status, and receive for ``seconds`` (or until
    ``min_scenes`` scene updates arrived, when > 0).

    Raises
    ------
    OSError, websockets exceptions
        When nothing listens at ``url``.
    """
    import websockets
    from websockets.typing import Subprotocol

    out = Received()
    decode: Any = None
    sub_topic: dict[int, str] = {}
    async with websockets.connect(
        url,
        subprotocols=[Subprotocol(p) for p in SUBPROTOCOLS],
        open_timeout=connect_timeout_s,
        max_size=None,
    ) as ws:
        end = time.monotonic() + seconds
        next_sub = 1
        while time.monotonic() < end:
            if min_scenes and len(out.scenes) >= min_scenes:
                break
            try:
                raw = await asyncio.wait_for(ws.recv(), timeout=max(0.01, end - time.monotonic()))
            except asyncio.TimeoutError:
                break
            arrival = time.time_ns()
            if isinstance(raw, str):
                msg = json.loads(raw)
                op = msg.get("op")
                if op == "serverInfo":
                    out.server_info = msg
                elif op == "advertise":
                    subs = []
                    for ch in msg.get("channels", []):
                        out.channels[ch["topic"]] = ch
                        if ch["topic"] in (SCENE_CHANNEL, STATUS_CHANNEL):
                            sub_topic[next_sub] = ch["topic"]
                            subs.append({"id": next_sub, "channelId": ch["id"]})
                            next_sub += 1
                        if ch["topic"] == SCENE_CHANNEL:
                            decode = protobuf_decoder(ch)
                    if subs:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                continue
            data = bytes(raw)
            if not data or data[0] != MESSAGE_DATA:
                continue
            sub_id, log_time = struct.unpack_from("<IQ", data, 1)
            payload = data[13:]
            topic = sub_topic.get(sub_id)
            if topic == SCENE_CHANNEL and decode is not None:
                out.scenes.append((arrival, log_time, decode(payload)))
            elif topic == STATUS_CHANNEL:
                out.statuses.append((arrival, json.loads(payload)))
    return out


def stamp_ns(ts: dict[str, Any] | None) -> int:
    """Nanoseconds of a decoded ``foxglove.Timestamp`` (``{"seconds": ..., "nanos": ...}`` or ISO)."""
    if not ts:
        return 0
    if isinstance(ts, str):  # json_format renders google.protobuf.Timestamp as RFC 3339
        from google.protobuf.timestamp_pb2 import Timestamp

        t = Timestamp()
        t.FromJsonString(ts)
        return int(t.ToNanoseconds())
    return int(ts.get("seconds", 0)) * 1_000_000_000 + int(ts.get("nanos", 0))


def robots_in(scene: dict[str, Any]) -> dict[str, tuple[float, float, int]]:
    """``{robot id: (x, y, stamp ns)}`` of the ``robot/<id>`` entities of a decoded SceneUpdate."""
    out: dict[str, tuple[float, float, int]] = {}
    for e in scene.get("entities", []):
        eid = str(e.get("id", ""))
        if eid.startswith("robot/") and e.get("cylinders"):
            p = e["cylinders"][0].get("pose", {}).get("position", {})
            out[eid[len("robot/") :]] = (
                float(p.get("x", 0.0)),
                float(p.get("y", 0.0)),
                stamp_ns(e.get("timestamp")),
            )
    return out


def _pct(values: Sequence[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, max(0, round(q * (len(s) - 1))))]


def summarise(rec: Received) -> dict[str, Any]:
    """Rate (Hz), pose and update latencies (ms: median, p95, max) and the last update's entities."""
    n = len(rec.scenes)
    out: dict[str, Any] = {"updates": n, "channels": sorted(rec.channels)}
    if n >= 2:
        span = (rec.scenes[-1][0] - rec.scenes[0][0]) * 1e-9
        out["rate_hz"] = round((n - 1) / span, 2) if span > 0 else None
    upd = [(a - lt) * 1e-6 for a, lt, _ in rec.scenes]
    pose_lat: list[float] = []
    seen: set[tuple[str, int]] = set()
    for a, _, sc in rec.scenes:
        for rid, (_, _, st) in robots_in(sc).items():
            if st > 0 and (rid, st) not in seen:  # first arrival of each pose only
                seen.add((rid, st))
                pose_lat.append((a - st) * 1e-6)
    for name, vals in (("update_latency_ms", upd), ("pose_latency_ms", pose_lat)):
        if vals:
            out[name] = {
                "median": round(_pct(vals, 0.5), 2),
                "p95": round(_pct(vals, 0.95), 2),
                "max": round(max(vals), 2),
                "count": len(vals),
            }
    if rec.scenes:
        last = rec.scenes[-1][2]
        out["entities"] = sorted(str(e.get("id")) for e in last.get("entities", []))
        out["robots"] = {k: [round(v[0], 3), round(v[1], 3)] for k, v in robots_in(last).items()}
    if rec.statuses:
        out["status"] = rec.statuses[-1][1].get("state")
    return out


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``formation-webview-probe``."""
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument("url", nargs="?", default="ws://localhost:8765", help="the web view's address")
    p.add_argument("--seconds", type=float, default=5.0, help="how long to listen, s")
    p.add_argument("--json", help="also write the figures to this JSON file")
    args = p.parse_args(argv)
    if not args.url.startswith(("ws://", "wss://")):
        print(f"{PROG}: error: URL must start with ws:// or wss://, got {args.url!r}", file=sys.stderr)
        return 2
    if not args.seconds > 0:
        print(f"{PROG}: error: --seconds must be > 0, got {args.seconds}", file=sys.stderr)
        return 2
    try:
        rec = asyncio.run(collect(args.url, args.seconds))
    except ImportError as ex:
        print(
            f"{PROG}: error: needs websockets and protobuf (pip install -e '.[webview]'): {ex}",
            file=sys.stderr,
        )
        return 2
    except (OSError, asyncio.TimeoutError) as ex:
        print(f"{PROG}: error: no Foxglove server at {args.url}: {ex}", file=sys.stderr)
        return 2
    except Exception as ex:  # websockets' handshake errors (InvalidURI, InvalidStatus...)
        print(f"{PROG}: error: cannot talk to {args.url}: {type(ex).__name__}: {ex}", file=sys.stderr)
        return 2
    s = summarise(rec)
    print(json.dumps(s, indent=1))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(s, f, indent=1)
    return 0 if s["updates"] else 1


if __name__ == "__main__":
    sys.exit(main())
