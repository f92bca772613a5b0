"""``formation-record``: record topics to a rosbag2 MCAP recording (no ``ros2 bag`` needed).

Usage::

    formation-record --out run.mcap                              # the stack's topics, seed_4 robots
    formation-record --out run.mcap --scenario config/scenarios/seed_4.yaml --duration 30
    formation-record --out poses.mcap --topics /jetbot1/pose /jetbot2/pose
    formation-record --out bag --robots jetbot1 jetbot2 --ros-args -r __ns:=/lab   # a directory

Default topics: for every robot ``pose``, ``plan``, ``cmd_vel``, ``ground_truth``, ``driver_status``;
and ``/formation/goal``, ``/formation/status``, ``/formation/markers``, ``/formation/obstacles``. A
topic is subscribed once a publisher offers it (its type and QoS are taken from the publisher, like
``ros2 bag record``: reliable only if every publisher is, transient local if every publisher is);
messages are written as received (raw CDR, no deserialisation), stamped with their arrival time. Stops
``--duration`` seconds after the first message, or on SIGINT/SIGTERM, and then writes the bag's metadata
(a recorder killed with SIGKILL leaves an unreadable bag). ``--out run.mcap`` (a name ending in
``.mcap``) writes one MCAP file, which Foxglove and ``ros2 bag info`` open; any other name, ``--out
bag``, writes a rosbag2 directory, ``bag/metadata.yaml`` and ``bag/bag_0.mcap`` (see
:mod:`formation_planner.ros.bag`). An output that cannot be created, or a disk that fills up, ends the
recording with ``formation-record: error: ...`` (exit 2).

Entry points: :class:`Recorder` (used by ``formation-demo`` too), :func:`main`.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from rclpy.node import Node

from formation_msgs_py import names

from .bag import BagError, BagWriter

PROG = "formation-record"
#: How often topics not yet offered are looked for, s.
DISCOVERY_PERIOD_S = 0.1
#: Per-robot topics recorded by default.
DEFAULT_ROBOT_TOPICS = (names.POSE, names.PLAN, names.CMD_VEL, names.GROUND_TRUTH, names.DRIVER_STATUS)
#: Stack-wide topics recorded by default.
DEFAULT_FORMATION_TOPICS = (names.GOAL_TOPIC, names.STATUS_TOPIC, names.MARKERS_TOPIC, names.OBSTACLES_TOPIC)


def message_class(msgtype: str) -> Any:
    """The rclpy message class of ``package/msg/Type``."""
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def default_topics(robot_ids: Sequence[str]) -> list[str]:
    return [*names.robot_topics(list(robot_ids), DEFAULT_ROBOT_TOPICS), *DEFAULT_FORMATION_TOPICS]


class Recorder:
    """Subscribes ``node`` to ``topics`` and writes every message into ``writer``.

    Parameters
    ----------
    topics : mapping of topic -> message type or None
        None: wait for a publisher and take its type and QoS; a type: subscribe at once with the stack's
        QoS for that topic (:mod:`formation_msgs_py.names`, VOLATILE durability).
    """

    def __init__(self, node: Any, writer: BagWriter, topics: Mapping[str, str | None]) -> None:
        self.node = node
        self.writer = writer
        self._lock = threading.Lock()
        self._subs: dict[str, Any] = {}
        self._pending = {t: None for t, tp in topics.items() if tp is None}
        self.errors: list[str] = []
        self.failed: str | None = None  # why the recording stopped (the writer failed), or None
        self.first_message: float | None = None  # monotonic time of the first message recorded
        for t, tp in topics.items():
            if tp is not None:
                self._subscribe(t, tp, self._known_qos(t))
        self._timer = node.create_timer(DISCOVERY_PERIOD_S, self._discover) if self._pending else None
        if self._pending:
            self._discover()

    @property
    def subscribed(self) -> list[str]:
        return sorted(self._subs)

    @property
    def waiting(self) -> list[str]:
        return sorted(self._pending)

    def _known_qos(self, topic: str) -> Any:
        from formation_msgs_py.qos import profile

        info = names.topic_info(topic)
        if info is not None:
            return profile(names.subscription_qos(info[1]))
        return profile(names.QosSettings(depth=10, reliable=False, transient_local=False))

    def _offered_qos(self, topic: str) -> Any:
        from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

        from formation_msgs_py.qos import profile

        pubs = self.node.get_publishers_info_by_topic(topic)
        reliable = bool(pubs) and all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in pubs)
        latched = bool(pubs) and all(
            p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in pubs
        )
        info = names.topic_info(topic)
        depth = max(info[1].depth, 10) if info is not None else 10
        return profile(names.QosSettings(depth=depth, reliable=reliable, transient_local=latched))

    def _discover(self) -> None:
        if not self._pending:
            return
        for topic in list(self._pending):
            # the type and QoS come from the publishers (a topic may be in the graph for its
            # subscribers only, or with a subscriber of another type: wait for a publisher)
            types = sorted({p.topic_type for p in self.node.get_publishers_info_by_topic(topic)})
            if not types:
                continue
            msgtype = types[0]
            if len(types) > 1:
                self.errors.append(f"{topic} is published with several types {types}: recording {msgtype}")
            del self._pending[topic]
            self._subscribe(topic, msgtype, self._offered_qos(topic))

    def _subscribe(self, topic: str, msgtype: str, qos: Any) -> None:
        if not self.writer.has_type(msgtype):
            self.errors.append(f"{topic}: type {msgtype} is unknown to rosbags, not recorded")
            return
        try:
            cls = message_class(msgtype)
        except (ImportError, AttributeError, ValueError):
            self.errors.append(f"{topic}: no Python message package for {msgtype}, not recorded")
            return
        self._subs[topic] = self.node.create_subscription(
            cls, topic, functools.partial(self._on_message, topic, msgtype), qos, raw=True
        )

    def _on_message(self, topic: str, msgtype: str, data: bytes) -> None:
        if self.first_message is None:
            self.first_message = time.monotonic()
        if self.failed is not None:
            return
        try:
            self.writer.write(topic, msgtype, int(self.node.get_clock().now().nanoseconds), data)
        except BagError as ex:
            self.failed = str(ex)


class RecordNode(Node):
    """``formation-record``'s node: a :class:`Recorder`, done ``duration`` s after its first message."""

    def __init__(
        self,
        out: Path,
        topics: Mapping[str, str | None],
        duration: float | None,
        overwrite: bool,
        **kwargs: Any,
    ) -> None:
        super().__init__(names.RECORD_NODE, **kwargs)
        self.writer = BagWriter(out, overwrite=overwrite)
        self.recorder = Recorder(self, self.writer, topics)
        self.duration = duration

    @property
    def done(self) -> bool:
        """True ``duration`` s after the first message, or once writing failed (``run_nodes`` then
        stops)."""
        if self.recorder.failed is not None:
            return True
        first = self.recorder.first_message
        return self.duration is not None and first is not None and time.monotonic() - first >= self.duration

    def close_writer(self) -> None:
        """Complete the recording (a failure is kept in ``recorder.failed``)."""
        try:
            self.writer.close()
        except BagError as ex:
            self.recorder.failed = self.recorder.failed or str(ex)

    def on_shutdown(self) -> None:
        self.close_writer()

    def destroy_node(self) -> None:
        self.close_writer()
        super().destroy_node()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument(
        "--out",
        required=True,
        help="recording to write: NAME.mcap (one MCAP file) or NAME (a rosbag2 directory, NAME/NAME_0.mcap)",
    )
    p.add_argument("--topics", nargs="+", help="topics to record (default: the stack's topics)")
    p.add_argument("--robots", nargs="+", help="robot ids for the default topics")
    p.add_argument("--scenario", help="take the robot ids from this scenario file (default: seed_4)")
    p.add_argument("--duration", type=float, help="stop this many seconds after the first message")
    p.add_argument("--overwrite", action="store_true", help="replace an existing recording")
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``formation-record``."""
    from formation_msgs_py.runtime import run_nodes, split_own_args

    from ..exceptions import FormationError
    from ..scenario import load_scenario
    from .settings import DEFAULT_SCENARIO, resolve_config_path

    own, ros_args = split_own_args(list(sys.argv[1:] if argv is None else argv))
    args = build_parser().parse_args(own)
    try:
        if args.topics:
            topics = list(args.topics)
        else:
            ids = args.robots or list(
                load_scenario(resolve_config_path(args.scenario or DEFAULT_SCENARIO, "--scenario")).ids
            )
            topics = default_topics(ids)
    except FormationError as ex:
        print(f"{PROG}: error: {ex}", file=sys.stderr)
        return 2
    holder: list[RecordNode] = []

    def build() -> list[Any]:
        rn = RecordNode(Path(args.out), {t: None for t in topics}, args.duration, args.overwrite)
        holder.append(rn)
        print(f"{PROG}: recording {len(topics)} topics to {args.out}", flush=True)
        return [rn]

    status = run_nodes(PROG, build, [PROG, *ros_args], errors=(BagError,))
    if holder:
        rn = holder[0]
        rn.close_writer()
        for e in rn.recorder.errors:
            print(f"{PROG}: {e}", file=sys.stderr)
        if rn.recorder.failed is not None:
            print(f"{PROG}: error: {rn.recorder.failed}", file=sys.stderr)
            status = 2
        counts = rn.writer.counts
        print(
            f"{PROG}: wrote {sum(counts.values())} messages on {len(counts)} topics to {args.out} "
            f"(MCAP file {rn.writer.storage_file})"
        )
        for t in sorted(counts):
            print(f"  {t}: {counts[t]}")
        if rn.recorder.waiting:
            print(f"{PROG}: never offered: {rn.recorder.waiting}", file=sys.stderr)
    return status


if __name__ == "__main__":
    sys.exit(main())
