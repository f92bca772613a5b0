"""``formation-replay``: publish a recorded bag with its original timing.

Usage::

    formation-replay run.mcap
    formation-replay test/data/replay_poses.mcap --topics /jetbot1/pose --rate 0.5
    formation-replay run.mcap --no-restamp --ros-args -r __ns:=/lab
    formation-replay run.mcap --wait-for-subscribers 10   # start once every topic has a subscriber

Messages are published in their recorded order, each at ``start + (t - t_first) / rate`` where ``t``
is its log (arrival) time. By default every ``std_msgs/Header`` stamp in a message is shifted by
``start - t_first``, so replayed poses look live to nodes that check ages (the planner and drivers
treat a pose older than their timeout as stale) while keeping each stamp's offset from its arrival;
``--no-restamp`` publishes the recorded bytes unchanged. Publishers use the stack's QoS for known
topics (:mod:`formation_msgs_py.names`), reliable volatile otherwise.

Exit status: 0 when the bag was played, 2 for a bad bag or arguments.

Entry point: :func:`main`.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from formation_msgs_py import names

from .bag import BagError, read_raw
from .record import message_class

PROG = "formation-replay"


def shift_stamps(msg: Any, offset_ns: int) -> None:
    """Add ``offset_ns`` to every non-zero ``std_msgs/Header`` stamp in an rclpy message (recursively)."""
    from formation_msgs_py.convert import ns_to_stamp, stamp_to_ns

    fields = msg.get_fields_and_field_types()
    for name, tp in fields.items():
        val = getattr(msg, name)
        if tp == "std_msgs/Header":
            ns = stamp_to_ns(val.stamp)
            if ns != 0:
                val.stamp = ns_to_stamp(ns + offset_ns)
        elif tp.startswith("sequence<") and "/" in tp:
            for v in val:
                if hasattr(v, "get_fields_and_field_types"):
                    shift_stamps(v, offset_ns)
        elif "/" in tp and hasattr(val, "get_fields_and_field_types"):
            shift_stamps(val, offset_ns)


def _publisher_qos(topic: str) -> Any:
    from formation_msgs_py.qos import profile

    info = names.topic_info(topic)
    return profile(
        info[1] if info is not None else names.QosSettings(depth=10, reliable=True, transient_local=False)
    )


def replay(
    node: Any,
    path: Path,
    topics: Sequence[str] | None = None,
    rate: float = 1.0,
    restamp: bool = True,
    delay: float = 0.0,
    should_stop: Any = None,
    wait_subscribers: float = 0.0,
) -> int:
    """Publish the recording at ``path`` from ``node``; returns the number of messages published.

    With ``wait_subscribers`` > 0, playback starts once every topic has a matched subscriber (or
    after that many seconds, with a warning naming the topics that have none), then ``delay`` s.
    """
    from rclpy.serialization import deserialize_message

    pubs: dict[tuple[str, str], Any] = {}
    classes: dict[str, Any] = {}
    messages = list(read_raw(path, topics))
    if not messages:
        return 0
    for topic, msgtype, _, _ in messages:
        if (topic, msgtype) not in pubs:
            try:
                classes[msgtype] = message_class(msgtype)
            except (ImportError, AttributeError, ValueError):
                raise BagError(
                    f"{path}: topic {topic} has message type {msgtype!r}, which no installed Python "
                    "message package provides (replay the other topics with --topics)"
                ) from None
            pubs[(topic, msgtype)] = node.create_publisher(classes[msgtype], topic, _publisher_qos(topic))
    if wait_subscribers > 0:
        end = time.monotonic() + wait_subscribers
        alone = [t for (t, _), pub in pubs.items() if pub.get_subscription_count() == 0]
        while alone and time.monotonic() < end and not (should_stop is not None and should_stop()):
            time.sleep(0.02)
            alone = [t for (t, _), pub in pubs.items() if pub.get_subscription_count() == 0]
        if alone:
            node.get_logger().warning(f"no subscriber after {wait_subscribers:g} s on {sorted(alone)}")
    if delay > 0:
        time.sleep(delay)
    t_first = messages[0][2]
    skipped: dict[str, int] = {}
    start_wall = time.monotonic()
    offset_ns = int(node.get_clock().now().nanoseconds) - t_first
    n = 0
    for topic, msgtype, t_ns, raw in messages:
        if should_stop is not None and should_stop():
            break
        due = start_wall + (t_ns - t_first) * 1e-9 / rate
        wait = due - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        pub = pubs[(topic, msgtype)]
        if restamp:
            try:
                msg = deserialize_message(raw, classes[msgtype])
            except RuntimeError:  # rclpy's RMWError: bytes that are not a valid message of the type
                skipped[topic] = skipped.get(topic, 0) + 1
                continue
            shift_stamps(msg, offset_ns)
            pub.publish(msg)
        else:
            pub.publish(raw)
        n += 1
    if skipped:
        node.get_logger().warning(f"skipped messages that cannot be deserialised: {skipped}")
    return n


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument("bag", help="recording: an MCAP file (run.mcap) or a rosbag2 directory")
    p.add_argument("--topics", nargs="+", help="only these topics (default: all)")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    p.add_argument(
        "--no-restamp", action="store_true", help="publish the recorded bytes, header stamps unchanged"
    )
    p.add_argument(
        "--delay", type=float, default=0.5, help="seconds to wait for subscribers to match (default 0.5)"
    )
    p.add_argument(
        "--wait-for-subscribers",
        type=float,
        default=0.0,
        metavar="TIMEOUT",
        help="first wait up to TIMEOUT s until every topic has a subscriber (default: do not wait)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``formation-replay``."""
    import signal

    import rclpy
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    from formation_msgs_py.runtime import init_rclpy, split_own_args

    own, ros_args = split_own_args(list(sys.argv[1:] if argv is None else argv))
    args = build_parser().parse_args(own)
    if not args.rate > 0:
        print(f"{PROG}: error: --rate must be > 0, got {args.rate}", file=sys.stderr)
        return 2
    if not args.wait_for_subscribers >= 0:
        print(
            f"{PROG}: error: --wait-for-subscribers must be >= 0, got {args.wait_for_subscribers}",
            file=sys.stderr,
        )
        return 2
    stop = {"flag": False}

    def on_signal(signum: int, frame: object) -> None:
        stop["flag"] = True

    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, on_signal)
    if not init_rclpy(PROG, [PROG, *ros_args], signal_handler_options=SignalHandlerOptions.NO):
        return 2
    node = Node(names.REPLAY_NODE)
    try:
        n = replay(
            node,
            Path(args.bag),
            args.topics,
            args.rate,
            not args.no_restamp,
            args.delay,
            lambda: stop["flag"],
            args.wait_for_subscribers,
        )
        print(f"{PROG}: published {n} messages from {args.bag}")
        time.sleep(0.2)  # let reliable messages leave before the node goes
        return 0
    except BagError as ex:
        print(f"{PROG}: error: {ex}", file=sys.stderr)
        return 2
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
