"""``formation-estop``: engage or release the emergency stop that every robot obeys on its own.

Usage::

    formation-estop                 # stop every robot; keeps the stop published until Ctrl-C
    formation-estop --once          # stop every robot, wait for the nodes to acknowledge, exit
    formation-estop --release       # release: drivers follow their plans again, the planner replans
    formation-estop --console       # ready in advance: Enter stops every robot, r + Enter releases
    formation-estop ... --ros-args -e 42   # ROS arguments last

The stop is ``std_msgs/Bool`` ``true`` on ``/formation/estop`` (reliable, transient local on both sides):
every ``jetbot-driver`` and ``jetbot-motors`` zeroes its robot at once, ``formation-sim-node`` stops its
simulated robots, and ``formation-planner`` shows ``estopped`` and holds every robot in place. They stay
stopped until a ``false`` arrives: leaving this command (Ctrl-C, or ``--once``) does not release it.

Starting a Python process and discovering the lab's nodes takes one to three seconds, during which the
robots drive on: for an operator's station, start ``formation-estop --console`` beforehand; it
discovers the nodes once, then each Enter stops every robot within milliseconds (``r`` and Enter
releases, ``q`` or end of input leaves it, the stop as it stands).

While ``formation-estop`` runs, its stop is latched for nodes that start later (a driver restarted by
systemd sees the standing stop); once it has exited only the running nodes remember it. It exits by
itself when another publisher releases the stop. The same from a stock ROS 2 install (the
``--qos-*`` flags are needed: the subscribers are transient local)::

    ros2 topic pub --once -w 1 --qos-durability transient_local --qos-reliability reliable \\
        /formation/estop std_msgs/msg/Bool "{data: true}"

Exit status: 0 done (or Ctrl-C while holding), 2 bad arguments, 3 no node subscribed within
``--timeout`` (the stop is still published: nodes that start while it runs will see it).

Entry point: :func:`main`.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from typing import Any

from formation_msgs_py import names

PROG = "formation-estop"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument("--release", action="store_true", help="release the stop (publish false) and exit")
    p.add_argument("--once", action="store_true", help="exit once the nodes have acknowledged the stop")
    p.add_argument(
        "--console",
        action="store_true",
        help="wait for the lab, then read commands: Enter stops, r releases, q quits",
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=3.0,
        help="seconds to wait for the nodes to subscribe and acknowledge (default 3)",
    )
    return p


def _wait_acked(pub: Any, timeout: float, settle: float = 1.0) -> int:
    """Wait for subscribers (until their number has not changed for ``settle`` s with at least one,
    or ``timeout``) and for every matched one to acknowledge; returns the number of subscribers.

    Counting from the first subscriber alone was not enough: a node discovered later than ``settle``
    after it (a loaded machine, or a lingering node of an earlier run seen first) missed a release,
    because the publisher, and with it the latched sample, was gone when it matched."""
    from rclpy.duration import Duration

    end = time.monotonic() + timeout
    last_n, changed = 0, time.monotonic()
    while time.monotonic() < end:
        n = pub.get_subscription_count()
        if n != last_n:
            last_n, changed = n, time.monotonic()
        if n > 0 and time.monotonic() - changed >= min(settle, timeout):
            break
        time.sleep(0.05)
    left = max(0.0, end - time.monotonic())
    pub.wait_for_all_acked(Duration(seconds=max(left, 0.1)))
    return int(pub.get_subscription_count())


def _console(pub: Any, timeout: float) -> int:
    """The ``--console`` loop: Enter (or ``s``) stops, ``r`` releases, ``q`` / end of input quits."""
    from std_msgs.msg import Bool

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    for sig in (signal.SIGINT, signal.SIGTERM):  # a blocking read of stdin must end on a signal
        signal.signal(sig, interrupt)
    try:
        return _console_loop(pub, timeout, Bool)
    except KeyboardInterrupt:
        return 0


def _console_loop(pub: Any, timeout: float, Bool: Any) -> int:
    end = time.monotonic() + timeout
    while pub.get_subscription_count() == 0 and time.monotonic() < end:
        time.sleep(0.05)
    time.sleep(min(1.0, max(0.0, end - time.monotonic())))  # let the rest of the lab be discovered
    print(
        f"{PROG}: ready, {pub.get_subscription_count()} node(s) subscribed to {names.ESTOP_TOPIC}. "
        "Enter: stop every robot; r + Enter: release; q: quit (the stop stays as it is)",
        flush=True,
    )
    for line in sys.stdin:
        cmd = line.strip().lower()
        if cmd in ("q", "quit", "exit"):
            break
        if cmd not in ("", "s", "stop", "r", "release"):
            print(f"{PROG}: unknown command {cmd!r}: Enter stops, r releases, q quits", flush=True)
            continue
        engage = cmd in ("", "s", "stop")
        t = time.monotonic()
        pub.publish(Bool(data=engage))
        from rclpy.duration import Duration

        pub.wait_for_all_acked(Duration(seconds=1.0))
        what = "e-stop ENGAGED" if engage else "e-stop released"
        print(f"{PROG}: {what}: {pub.get_subscription_count()} node(s) acknowledged within "
              f"{1e3 * (time.monotonic() - t):.0f} ms", flush=True)  # fmt: skip
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``formation-estop``."""
    from formation_msgs_py.runtime import split_own_args

    own, ros_args = split_own_args(list(sys.argv[1:] if argv is None else argv))
    args = build_parser().parse_args(own)
    if not args.timeout > 0:
        print(f"{PROG}: error: --timeout must be > 0, got {args.timeout}", file=sys.stderr)
        return 2
    if args.console and (args.release or args.once):
        print(f"{PROG}: error: --console takes no --release or --once", file=sys.stderr)
        return 2
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Bool

    from formation_msgs_py.qos import profile

    stop = threading.Event()
    released = threading.Event()
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=[PROG, *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    node = Node(names.ESTOP_NODE)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    try:
        pub = node.create_publisher(Bool, names.ESTOP_TOPIC, profile(names.ESTOP_QOS))
        if args.console:
            spinner.start()
            return _console(pub, args.timeout)
        engage = not args.release
        pub.publish(Bool(data=engage))
        t_pub = time.monotonic()
        what = "e-stop engaged" if engage else "e-stop released"
        if engage and not args.once:

            def on_estop(msg: Any) -> None:
                if not msg.data:
                    released.set()
                    stop.set()

            node.create_subscription(
                Bool, names.ESTOP_TOPIC, on_estop, profile(names.subscription_qos(names.ESTOP_QOS))
            )
        spinner.start()
        n = _wait_acked(pub, args.timeout)
        if n == 0:
            print(
                f"{PROG}: {what} on {names.ESTOP_TOPIC}, but no node subscribed within {args.timeout:g} s "
                f"(is ROS_DOMAIN_ID that of the lab?)",
                file=sys.stderr,
            )
        else:
            print(f"{PROG}: {what} on {names.ESTOP_TOPIC}: {n} node(s) acknowledged "
                  f"within {time.monotonic() - t_pub:.2f} s")  # fmt: skip
        if not engage or args.once:
            return 0 if n > 0 else 3
        print(
            f"{PROG}: holding the stop for nodes that start later; Ctrl-C exits (the stop stays engaged), "
            f"`{PROG} --release` releases it",
            flush=True,
        )
        while not stop.wait(0.2):
            pass
        if released.is_set():
            print(f"{PROG}: the stop was released by another publisher")
        return 0
    finally:
        executor.shutdown(timeout_sec=1.0)
        if spinner.is_alive():
            spinner.join(timeout=2.0)
        node.destroy_node()
        rclpy.try_shutdown()
        for s, h in old.items():
            signal.signal(s, h)


if __name__ == "__main__":
    sys.exit(main())
