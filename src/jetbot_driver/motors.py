"""The motors node's decisions without ROS (pure; no numpy): when the wheels follow ``cmd_vel`` and when
they are zeroed.

:class:`MotorGate` is fed every velocity command, every e-stop message and, from the watchdog thread,
the time; each call returns a :class:`MotorDecision` to write to the motors, or None (nothing to
write). The wheels are zeroed, and stay zero until the next fresh command, when:

* no command has arrived for ``cmd_timeout_s`` (``timeout``; the watchdog's :meth:`MotorGate.check`);
* the e-stop is engaged (``estop``): commands are ignored until it is released, and after the
  release the wheels wait for a command that arrives after it;
* the node is shutting down (``shutdown``).

Right after start the node holds (:meth:`MotorGate.on_command` with ``hold``; the node decides, see
:func:`estop_hold`): a standing stop is latched (transient local), but DDS may deliver commands
before the latched stop, and the wheels must not turn before the stop is known.

A stamped command older than ``cmd_timeout_s`` when it arrives (a backlog delivered after a stall) is
ignored, and so is every command while the e-stop stands. A command with a NaN or infinite value
zeroes the wheels. Times are the caller's monotonic clock, s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum


class MotorStop(str, Enum):
    """Why the motors are at zero (None in :attr:`MotorGate.reason`: following the commands)."""

    NO_COMMAND = "no_command"  # none yet (since start, or since the e-stop was released)
    TIMEOUT = "timeout"  # the last command is older than cmd_timeout_s
    ESTOP = "estop"  # /formation/estop is true
    SHUTDOWN = "shutdown"  # SIGINT, SIGTERM or exit


@dataclass(frozen=True)
class MotorDecision:
    """What to write to the motors: body velocity ``v`` (m/s), ``omega`` (rad/s); ``reason`` when zeroed."""

    v: float
    omega: float
    reason: MotorStop | None = None

    @property
    def zero(self) -> bool:
        return self.v == 0.0 and self.omega == 0.0


class MotorGate:
    """Command timeout and e-stop of one robot's motors.

    Parameters
    ----------
    cmd_timeout_s : float
        A command older than this (by arrival) no longer drives the wheels, s.
    """

    def __init__(self, cmd_timeout_s: float) -> None:
        if not cmd_timeout_s > 0:
            raise ValueError(f"cmd_timeout_s must be > 0, got {cmd_timeout_s}")
        self.cmd_timeout_s = float(cmd_timeout_s)
        self.reason: MotorStop | None = MotorStop.NO_COMMAND
        self.estop = False
        self.last_cmd: tuple[float, float] = (0.0, 0.0)
        self.last_received: float | None = None
        self.commands = 0  # commands that drove the wheels
        self.ignored_estop = 0  # commands ignored while the e-stop stood
        self.ignored_stale = 0  # stamped commands already older than the timeout
        self.ignored_starting = 0  # commands before the start-up hold ended
        self.timeouts = 0  # times the watchdog zeroed the wheels

    def on_command(
        self, v: float, omega: float, received: float, age: float | None = None, hold: bool = False
    ) -> MotorDecision | None:
        """A velocity command that arrived at ``received``; ``age`` is how old its stamp is (None for a
        plain ``Twist``); ``hold``: the node is still waiting to learn whether an e-stop stands
        (:func:`estop_hold`). Returns what to write, or None when it is ignored (the wheels stay as
        they are: zero)."""
        if self.reason is MotorStop.SHUTDOWN:
            return None
        if self.estop:
            self.ignored_estop += 1
            return None
        if hold:
            self.ignored_starting += 1
            return None
        if age is not None and age > self.cmd_timeout_s:
            self.ignored_stale += 1
            return None
        if not (math.isfinite(v) and math.isfinite(omega)):
            v, omega = 0.0, 0.0
        self.last_cmd = (float(v), float(omega))
        self.last_received = float(received)
        self.reason = None
        self.commands += 1
        return MotorDecision(float(v), float(omega))

    def on_estop(self, engaged: bool) -> MotorDecision | None:
        """An e-stop message: engaged zeroes the wheels (every time: re-asserting zero is harmless);
        a release lets the next command drive them. Returns what to write, or None."""
        if self.reason is MotorStop.SHUTDOWN:
            return None
        if engaged:
            self.estop = True
            self.reason = MotorStop.ESTOP
            return MotorDecision(0.0, 0.0, MotorStop.ESTOP)
        if self.estop:
            self.estop = False
            self.reason = MotorStop.NO_COMMAND
            self.last_received = None
        return None

    def check(self, now: float) -> MotorDecision | None:
        """The watchdog, called periodically: a zero decision once the last command is older than
        ``cmd_timeout_s`` (once per timeout), else None."""
        expired = self.last_received is not None and now - self.last_received > self.cmd_timeout_s
        if self.reason is None and expired:
            self.reason = MotorStop.TIMEOUT
            self.timeouts += 1
            return MotorDecision(0.0, 0.0, MotorStop.TIMEOUT)
        return None

    def on_shutdown(self) -> MotorDecision:
        """The node is stopping: zero, and nothing drives the wheels any more."""
        self.reason = MotorStop.SHUTDOWN
        return MotorDecision(0.0, 0.0, MotorStop.SHUTDOWN)

    def command_age(self, now: float) -> float | None:
        """Seconds since the last command that drove the wheels (None: none yet)."""
        return None if self.last_received is None else max(0.0, now - self.last_received)


def estop_hold(
    since_start: float, estop_seen: bool, estop_publishers: int, startup_hold_s: float, estop_wait_s: float
) -> bool:
    """Whether a robot node that started ``since_start`` s ago still waits to learn whether an e-stop
    stands: until the first e-stop message; at least ``startup_hold_s`` when no e-stop publisher is
    known (discovery may not have found it yet), and up to ``estop_wait_s`` while one is known but its
    latched message has not arrived."""
    if estop_seen:
        return False
    if since_start < startup_hold_s:
        return True
    return estop_publishers > 0 and since_start < estop_wait_s
