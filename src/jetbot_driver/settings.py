"""Settings of the JetBot driver (typed, frozen; defaults here, overrides from ROS parameters).

The driver node declares one ROS parameter per field (nested settings as dotted names, e.g.
``limits.v_max``, ``gains.k_x``, ``motors.backend``); ``config/ros/driver.yaml`` lists them all with
their defaults. Values are checked by :func:`formation_planner.config.from_mapping`, so a bad one is
rejected with the parameter's name and the value.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .controller import TrackingGains, VelocityLimits
from .kinematics import DiffDriveGeometry
from .safety import Timeouts

#: Motor backends: ``none`` publishes ``cmd_vel`` only; ``motorkit`` also drives the JetBot's Adafruit
#: motor HAT (``pip install 'formation-stack[jetbot]'``).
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


@dataclass(frozen=True)
class DriverSettings:
    """Everything the driver node reads from its parameters.

    Attributes
    ----------
    control_rate_hz : float
        Rate of the control loop and of ``cmd_vel``, Hz (it also bounds how late a stop comes: a stop
        is commanded within one period after a timeout expires).
    timeouts : Timeouts
        ``pose_timeout_s`` (0.5 s) and ``plan_timeout_s`` (1.5 s): with 20 Hz control the robot stops
        within 0.55 s of losing its poses.
    limits : VelocityLimits
        The robot's command limits (m/s, rad/s); every command is saturated to them.
    gains : TrackingGains
        Gains of the tracking controller (:func:`jetbot_driver.controller.tracking_command`).
    latency_compensation : bool
        Predict the pose from its capture stamp to now with the commands sent since (a camera pose is
        tens of milliseconds old when it arrives).
    cmd_vel_stamped : bool
        Publish ``geometry_msgs/TwistStamped`` (Nav2 and ros2_control on Jazzy) instead of ``Twist``.
    base_frame : str
        ``header.frame_id`` of a stamped command.
    status_period_s : float
        Period of ``driver_status`` messages (also sent at once when the state changes), s.
    motors : MotorSettings
        Backend and wheel calibration.
    """

    control_rate_hz: float = field(default=20.0, metadata={"gt": 0.0, "le": 1000.0})
    timeouts: Timeouts = field(default_factory=Timeouts)
    limits: VelocityLimits = field(default_factory=VelocityLimits)
    gains: TrackingGains = field(default_factory=TrackingGains)
    latency_compensation: bool = True
    cmd_vel_stamped: bool = False
    base_frame: str = "base_link"
    status_period_s: float = field(default=0.5, metadata={"gt": 0.0})
    motors: MotorSettings = field(default_factory=MotorSettings)
