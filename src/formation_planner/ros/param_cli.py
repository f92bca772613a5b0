"""``formation-param``: list, read and set the parameters of a running node (no ``ros2`` CLI needed).

Usage::

    formation-param list /jetbot1/jetbot_driver                  # every parameter: value, live or read-only
    formation-param get /jetbot1/jetbot_driver limits.v_max timeouts.pose_timeout_s
    formation-param set /jetbot1/jetbot_driver limits.v_max 0.2  # NAME VALUE [NAME VALUE ...]
    formation-param set /formation_planner time_limit_s 0.05 deadline_s 0.1
    formation-param ... --ros-args -e 42                          # ROS arguments last

The node is named by its fully qualified name (``/<namespace>/<name>``; the stack's nodes are listed
in :mod:`formation_msgs_py.names`). Values are YAML scalars or lists, as with ``ros2 param set``
(``0.2``, ``true``, ``[jetbot1, jetbot2]``, ``"text"``). The stack's nodes refuse a set of a read-only
parameter and a value out of range, with the reason; ``set`` sends all its pairs at once (atomically:
either every value is taken or none) and prints the node's answer. The same from a stock ROS 2
install: ``ros2 param set /jetbot1/jetbot_driver limits.v_max 0.2``.

Exit status: 0 done, 1 refused (the reason is printed), 2 bad arguments, 3 no such node answered
within ``--timeout``.

Entry point: :func:`main`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

import yaml

PROG = "formation-param"


def parse_value(text: str) -> Any:
    """A command-line value as a parameter value (YAML: ``0.2``, ``true``, ``[a, b]``, ``text``).

    Raises
    ------
    ValueError
        For text that is not YAML, a mapping, or a list mixing types.
    """
    try:
        v = yaml.safe_load(text)
    except yaml.YAMLError as ex:
        raise ValueError(f"{text!r} is not a value ({str(ex).splitlines()[0]})") from None
    if isinstance(v, dict):
        raise ValueError(f"{text!r}: a parameter value is a scalar or a list, not a mapping")
    if isinstance(v, list):
        kinds = {type(x) for x in v}
        if kinds == {int, float}:
            v = [float(x) for x in v]
        elif len(kinds) > 1:
            raise ValueError(f"{text!r}: the items of a list parameter must have one type")
    if v is None:
        raise ValueError(f"{text!r}: give a value (use quotes for the text 'null')")
    return v


def pairs(items: Sequence[str]) -> list[tuple[str, Any]]:
    """``NAME VALUE NAME VALUE ...`` as ``[(name, value), ...]`` (raises ValueError)."""
    if not items or len(items) % 2:
        raise ValueError("set needs NAME VALUE pairs")
    return [(items[i], parse_value(items[i + 1])) for i in range(0, len(items), 2)]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    p.add_argument("command", choices=["list", "get", "set"])
    p.add_argument("node", help="fully qualified node name, e.g. /jetbot1/jetbot_driver")
    p.add_argument("items", nargs="*", help="get: NAME...; set: NAME VALUE [NAME VALUE ...]")
    p.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the node (default 10)")
    return p


def _value(msg: Any) -> Any:
    from rclpy.parameter import parameter_value_to_python

    return parameter_value_to_python(msg)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``formation-param``."""
    from formation_msgs_py.runtime import split_own_args

    own, ros_args = split_own_args(list(sys.argv[1:] if argv is None else argv))
    args = build_parser().parse_args(own)
    if not args.node.startswith("/"):
        args.node = "/" + args.node
    try:
        todo = pairs(args.items) if args.command == "set" else []
    except ValueError as ex:
        print(f"{PROG}: error: {ex}", file=sys.stderr)
        return 2
    if args.command == "get" and not args.items:
        print(f"{PROG}: error: get needs parameter names", file=sys.stderr)
        return 2
    import rclpy
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    rclpy.init(args=[PROG, *ros_args])
    node = Node("formation_param")
    try:
        client = AsyncParameterClient(node, args.node)
        if not client.wait_for_services(timeout_sec=args.timeout):
            print(f"{PROG}: no node {args.node} answered within {args.timeout:g} s", file=sys.stderr)
            return 3

        def call(future: Any) -> Any:
            rclpy.spin_until_future_complete(node, future, timeout_sec=args.timeout)
            if not future.done() or future.result() is None:
                raise TimeoutError(f"{args.node} did not answer within {args.timeout:g} s")
            return future.result()

        if args.command == "set":
            params = [Parameter(n, value=v) for n, v in todo]
            res = call(client.set_parameters_atomically(params)).result
            if not res.successful:
                print(f"{PROG}: refused: {res.reason}", file=sys.stderr)
                return 1
            print(f"{PROG}: set " + ", ".join(f"{n}={v!r}" for n, v in todo))
            return 0
        names = list(args.items)
        if args.command == "list":
            names = sorted(call(client.list_parameters([], 0)).result.names)
        values = call(client.get_parameters(names)).values
        descs = call(client.describe_parameters(names)).descriptors
        for n, v, d in zip(names, values, descs, strict=False):
            tag = "read-only" if d.read_only else "live"
            extra = f"  ({d.additional_constraints})" if d.additional_constraints else ""
            print(f"{n}: {_value(v)!r}  [{tag}]{extra}")
        return 0
    except TimeoutError as ex:
        print(f"{PROG}: {ex}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
