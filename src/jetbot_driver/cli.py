"""``jetbot-driver``: one JetBot's driver (tracking controller + safety gate + motors) as a ROS 2 node.

Usage (one per robot, the namespace is the robot id)::

    jetbot-driver --ros-args -r __ns:=/jetbot1
    jetbot-driver --ros-args -r __ns:=/jetbot1 --params-file config/ros/driver.yaml
    jetbot-driver --ros-args -r __ns:=/jetbot1 -p motors.backend:=motorkit -p limits.v_max:=0.25

With no parameters file every parameter takes its documented default (``config/ros/driver.yaml``
lists them): 20 Hz control, pose timeout 0.5 s, plan timeout 1.5 s, no motor backend (publish
``cmd_vel`` only). SIGINT or SIGTERM: zero velocity is published and the motors stopped before exit.

Exit status: 0 after a signal, 1 when a callback failed, 2 for bad parameters or a missing backend.

Entry point: :func:`main`.
"""

from __future__ import annotations

import sys

PROG = "jetbot-driver"


def main(argv: list[str] | None = None) -> int:
    from formation_msgs_py.runtime import run_nodes, split_own_args

    args = [PROG, *(sys.argv[1:] if argv is None else argv)]
    own, _ = split_own_args(args[1:])
    if own:
        if own[0] in ("-h", "--help"):
            print(__doc__)
            return 0
        print(f"{PROG}: error: unexpected arguments {own}; give parameters after --ros-args", file=sys.stderr)
        return 2

    from .backends import DriverError
    from .node import DriverNode

    return run_nodes(PROG, lambda: [DriverNode()], args, errors=(DriverError,))


if __name__ == "__main__":
    sys.exit(main())
