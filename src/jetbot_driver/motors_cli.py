"""``jetbot-motors`` and ``jetbot-motors-off``: the JetBot's motor HAT, driven from ``cmd_vel`` or zeroed.

Usage (one ``jetbot-motors`` per robot, the namespace is the robot id)::

    jetbot-motors --ros-args -r __ns:=/jetbot1 -p motors.backend:=motorkit
    jetbot-motors --ros-args -r __ns:=/jetbot1 --params-file config/ros/motors.yaml
    jetbot-motors-off                      # every channel of the HAT at 0x60 to throttle 0, then exit
    jetbot-motors-off --i2c-address 0x61

``jetbot-motors`` (:class:`jetbot_driver.motors_node.MotorsNode`) is the only process that writes to
the HAT. It zeroes the wheels when no command has arrived for ``cmd_timeout_s`` (0.25 s), on
``/formation/estop`` true (until a false), on SIGINT and SIGTERM, and at exit. With no parameters
file every parameter takes its documented default (``config/ros/motors.yaml``); the default backend
``none`` drives nothing (set ``motors.backend:=motorkit`` on a JetBot).

``jetbot-motors-off`` needs no ROS: it opens the HAT, sets every channel to 0 and exits (the systemd
unit's ``ExecStopPost``, so that even a killed ``jetbot-motors`` leaves the motors off).

Exit status: 0 after a signal (or once the HAT is zeroed), 1 when a callback failed (or the HAT could
not be zeroed), 2 for bad parameters or arguments, or a missing backend.

Entry points: :func:`main`, :func:`off_main`.
"""

from __future__ import annotations

import argparse
import sys

PROG = "jetbot-motors"
OFF_PROG = "jetbot-motors-off"


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``jetbot-motors``; returns the exit status (2 for bad parameters)."""
    from formation_msgs_py.runtime import node_main

    from .backends import DriverError

    def build() -> list[object]:
        from .motors_node import MotorsNode

        return [MotorsNode()]

    return node_main(PROG, __doc__, build, argv, errors=(DriverError,))


def _address(text: str) -> int:
    try:
        v = int(text, 0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an I2C address: {text!r} (e.g. 0x60 or 96)") from None
    if not 0 <= v <= 127:
        raise argparse.ArgumentTypeError(f"I2C address {text} is outside 0..127")
    return v


def off_main(argv: list[str] | None = None) -> int:
    """Entry point of ``jetbot-motors-off``: zero every channel of the motor HAT once."""
    from .backends import DriverError, zero_hat
    from .motor_settings import MotorSettings

    p = argparse.ArgumentParser(prog=OFF_PROG, description="Set every motor of the JetBot's HAT to 0.")
    p.add_argument(
        "--i2c-address",
        type=_address,
        default=MotorSettings.i2c_address,
        help=f"the motor HAT's I2C address (default {MotorSettings.i2c_address:#x})",
    )
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        channels = zero_hat(args.i2c_address)
    except DriverError as ex:
        print(f"{OFF_PROG}: error: {ex}", file=sys.stderr)
        return 1
    except Exception as ex:  # an I2C write failed
        print(f"{OFF_PROG}: error: writing to the HAT at {args.i2c_address:#x} failed: {ex}", file=sys.stderr)
        return 1
    print(f"{OFF_PROG}: motor HAT at {args.i2c_address:#x}: channels {channels} at throttle 0")
    return 0


if __name__ == "__main__":
    sys.exit(main())
