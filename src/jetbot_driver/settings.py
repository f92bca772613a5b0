"""Settings of the JetBot driver (typed, frozen; defaults here, overrides from ROS parameters).

The driver node declares one ROS parameter per field (nested settings as dotted names, e.g.
``limits.v_max``, ``gains.k_x``); ``config/ros/driver.yaml`` lists them all with their defaults.
Values are checked by :func:`formation_planner.config.from_mapping`, so a bad one is rejected with
the parameter's name and the value. The driver does not drive the motors: ``jetbot-motors`` does
(its settings: :mod:`jetbot_driver.motor_settings`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .barrier import BarrierSettings
from .controller import TrackingGains, VelocityLimits
from .motor_settings import BACKENDS, MotorSettings, MotorsNodeSettings
from .safety import Timeouts

# The motor settings moved to jetbot_driver.motor_settings with the motors node; kept importable here.
__all__ = ["BACKENDS", "DriverSettings", "MotorSettings", "MotorsNodeSettings"]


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
    diagnostics_period_s : float
        Period of the driver's report on ``/diagnostics``, s.
    startup_hold_s, estop_wait_s : float
        After start the driver commands zero until it knows whether an e-stop stands: until the first
        e-stop message, at least ``startup_hold_s``, and up to ``estop_wait_s`` while an e-stop
        publisher is known whose latched message has not arrived (as ``jetbot-motors``), s.
    barrier : BarrierSettings
        The control-barrier safety filter on every command (:mod:`jetbot_driver.barrier`): against the
        obstacles and walls of ``/formation/world`` and the other robots, from their own pose topics.
    neighbour_window_s : float
        Span of the other robots' poses over which their velocities are estimated, s.
    """

    control_rate_hz: float = field(default=20.0, metadata={"gt": 0.0, "le": 1000.0})
    timeouts: Timeouts = field(default_factory=Timeouts)
    limits: VelocityLimits = field(default_factory=VelocityLimits)
    gains: TrackingGains = field(default_factory=TrackingGains)
    latency_compensation: bool = True
    cmd_vel_stamped: bool = False
    base_frame: str = "base_link"
    status_period_s: float = field(default=0.5, metadata={"gt": 0.0})
    diagnostics_period_s: float = field(default=1.0, metadata={"gt": 0.0})
    startup_hold_s: float = field(default=MotorsNodeSettings.startup_hold_s, metadata={"ge": 0.0, "le": 10.0})
    estop_wait_s: float = field(default=MotorsNodeSettings.estop_wait_s, metadata={"ge": 0.0, "le": 60.0})
    barrier: BarrierSettings = field(default_factory=BarrierSettings)
    neighbour_window_s: float = field(default=0.3, metadata={"gt": 0.0, "le": 5.0})
