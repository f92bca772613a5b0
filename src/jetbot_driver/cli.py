"""``jetbot-driver``: one JetBot's driver (tracking controller + safety gate + e-stop) as a ROS 2 node.

Usage (one per robot, the namespace is the robot id)::

    jetbot-driver --ros-args -r __ns:=/jetbot1
    jetbot-driver --ros-args -r __ns:=/jetbot1 --params-file config/ros/driver.yaml
    jetbot-driver --ros-args -r __ns:=/jetbot1 -p limits.v_max:=0.25

With no parameters file every parameter takes its documented default (``config/ros/driver.yaml``
lists them): 20 Hz control, pose timeout 0.5 s, plan timeout 1.5 s. The driver publishes ``cmd_vel``;
``jetbot-motors`` (beside it on the robot) drives the wheels from it. ``/formation/estop`` true:
zero at once, until a false. SIGINT or SIGTERM: zero velocity is published before exit.

Exit status: 0 after a signal, 1 when a callback failed, 2 for bad parameters (``motors.*``
parameters included: they belong to ``jetbot-motors``).

Entry point: :func:`main`.
"""

from __future__ import annotations

import sys

PROG = "jetbot-driver"


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``jetbot-driver``; returns the exit status (2 for bad parameters)."""
    from formation_msgs_py.runtime import node_main

    def build() -> list[object]:
        from .node import DriverNode

        return [DriverNode()]

    from .backends import DriverError

    return node_main(PROG, __doc__, build, argv, errors=(DriverError,))


if __name__ == "__main__":
    sys.exit(main())
