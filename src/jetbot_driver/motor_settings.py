"""Settings of ``jetbot-motors``, the only process that writes to a JetBot's motor HAT (typed, frozen; no
numpy, no solver stack).

:class:`MotorSettings` is the backend and the wheel calibration; :class:`MotorsNodeSettings` everything
the motors node reads from its ROS parameters (``config/ros/motors.yaml`` lists them with their
defaults). ``cmd_timeout_s`` is also the simulator's parameter (``formation-sim-node`` takes its
default from here), so the simulated JetBots stop exactly as real ones do when commands stop.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .kinematics import DiffDriveGeometry

#: Motor backends: ``none`` drives nothing (remembers the throttles); ``motorkit`` drives the JetBot's
#: Adafruit motor HAT (``pip install 'formation-stack[jetbot]'``).
BACKENDS = ("none", "motorkit")


@dataclass(frozen=True)
class MotorSettings:
    """The motor backend and the calibration of the wheels."""

    backend: str = field(default="none", metadata={"choices": BACKENDS, "doc": "none | motorkit"})
    wheel_separation_m: float = field(default=DiffDriveGeometry.wheel_separation_m, metadata={"gt": 0.0})
    wheel_diameter_m: float = field(default=DiffDriveGeometry.wheel_diameter_m, metadata={"gt": 0.0})
    max_wheel_speed_radps: float = field(
        default=20.0, metadata={"gt": 0.0, "doc": "wheel speed at throttle 1, rad/s (calibrate)"}
    )
    left_channel: int = field(default=1, metadata={"ge": 1, "le": 4, "doc": "motor HAT channel, left wheel"})
    right_channel: int = field(
        default=2, metadata={"ge": 1, "le": 4, "doc": "motor HAT channel, right wheel"}
    )
    i2c_address: int = field(default=0x60, metadata={"ge": 0, "le": 127, "doc": "motor HAT I2C address"})
    left_scale: float = field(default=1.0, metadata={"ge": -2.0, "le": 2.0, "doc": "left trim, -1 reverses"})
    right_scale: float = field(
        default=1.0, metadata={"ge": -2.0, "le": 2.0, "doc": "right trim, -1 reverses"}
    )
    min_throttle: float = field(default=0.0, metadata={"ge": 0.0, "lt": 1.0, "doc": "motor dead band"})

    @property
    def geometry(self) -> DiffDriveGeometry:
        return DiffDriveGeometry(self.wheel_separation_m, self.wheel_diameter_m)


#: Metadata of ``cmd_timeout_s`` (shared with the simulator's parameter of the same name).
CMD_TIMEOUT_META = {
    "gt": 0.0,
    "le": 5.0,
    "doc": "no velocity command for this long: the wheels are zeroed, s",
}


@dataclass(frozen=True)
class MotorsNodeSettings:
    """Everything ``jetbot-motors`` reads from its parameters.

    Attributes
    ----------
    cmd_timeout_s : float
        No command for this long (by arrival; a stamped command older than this is ignored too): the
        motors are zeroed until the next fresh command, s. ``diff_drive_controller``'s
        ``cmd_vel_timeout``; the default 0.25 s is five periods of the driver's 20 Hz commands.
    startup_hold_s : float
        After start, commands are ignored this long unless an e-stop message arrives first, so that a
        standing e-stop (latched) is known before the wheels turn, s.
    estop_wait_s : float
        ...and up to this long after start while an e-stop publisher is known whose latched message has
        not arrived yet, s.
    watchdog_rate_hz : float
        Rate of the watchdog thread that enforces the timeout (its own thread, not an executor
        callback): the motors are zeroed at most ``1 / watchdog_rate_hz`` after the timeout, Hz.
    cmd_vel_stamped : bool
        Subscribe to ``geometry_msgs/TwistStamped`` instead of ``Twist`` (as the driver publishes with
        its ``cmd_vel_stamped``).
    diagnostics_period_s : float
        Period of the ``/diagnostics`` report, s.
    motors : MotorSettings
        Backend and wheel calibration.
    """

    cmd_timeout_s: float = field(default=0.25, metadata=CMD_TIMEOUT_META)
    startup_hold_s: float = field(default=1.0, metadata={"ge": 0.0, "le": 10.0})
    estop_wait_s: float = field(default=3.0, metadata={"ge": 0.0, "le": 60.0})
    watchdog_rate_hz: float = field(default=50.0, metadata={"ge": 5.0, "le": 1000.0})
    cmd_vel_stamped: bool = False
    diagnostics_period_s: float = field(default=1.0, metadata={"gt": 0.0})
    motors: MotorSettings = field(default_factory=MotorSettings)
