"""Differential-drive kinematics of the JetBot (pure: numbers in, numbers out).

Entry points
------------
:func:`wheel_speeds`, :func:`body_velocity`
    Body velocity ``(v, omega)`` to left/right wheel rim speeds (m/s) and back.
:func:`wheel_throttles`
    Body velocity to motor throttles in [-1, 1] for a motor whose wheel turns at
    ``max_wheel_speed_radps`` at full throttle; when a wheel would exceed full throttle both are scaled
    down together, so the robot drives the commanded curve, only slower.

Conventions: ``v`` forward (m/s), ``omega`` counter-clockwise (rad/s), wheel separation ``L`` between the
wheel contact points (m): ``v_left = v - omega L / 2``, ``v_right = v + omega L / 2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class DiffDriveGeometry:
    """Wheel geometry of a differential-drive robot (defaults: the NVIDIA JetBot)."""

    wheel_separation_m: float = field(default=0.1016, metadata={"gt": 0.0, "doc": "between the wheels, m"})
    wheel_diameter_m: float = field(default=0.060325, metadata={"gt": 0.0, "doc": "wheel diameter, m"})

    @property
    def wheel_radius_m(self) -> float:
        return 0.5 * self.wheel_diameter_m


def wheel_speeds(v: float, omega: float, geom: DiffDriveGeometry) -> tuple[float, float]:
    """Left and right wheel rim speeds, m/s."""
    half = 0.5 * omega * geom.wheel_separation_m
    return v - half, v + half


def body_velocity(left: float, right: float, geom: DiffDriveGeometry) -> tuple[float, float]:
    """``(v, omega)`` of wheel rim speeds ``left``, ``right`` (m/s)."""
    return 0.5 * (left + right), (right - left) / geom.wheel_separation_m


def wheel_angular_speeds(v: float, omega: float, geom: DiffDriveGeometry) -> tuple[float, float]:
    """Left and right wheel angular speeds, rad/s."""
    left, right = wheel_speeds(v, omega, geom)
    return left / geom.wheel_radius_m, right / geom.wheel_radius_m


def wheel_throttles(
    v: float,
    omega: float,
    geom: DiffDriveGeometry,
    max_wheel_speed_radps: float,
    left_scale: float = 1.0,
    right_scale: float = 1.0,
    min_throttle: float = 0.0,
) -> tuple[float, float]:
    """Motor throttles ``(left, right)`` in [-1, 1] for body velocity ``(v, omega)``.

    Parameters
    ----------
    max_wheel_speed_radps : float
        Wheel angular speed at throttle 1, rad/s (measure it: the JetBot's TT motors vary).
    left_scale, right_scale : float
        Per-motor factors (trim a motor that runs fast; -1 reverses a motor wired backwards).
    min_throttle : float
        Dead band of the motors: a non-zero throttle smaller than this is raised to it (a motor below its
        stall throttle does not turn); zero stays zero.
    """
    if not (math.isfinite(v) and math.isfinite(omega)):
        return 0.0, 0.0
    wl, wr = wheel_angular_speeds(v, omega, geom)
    tl, tr = wl / max_wheel_speed_radps, wr / max_wheel_speed_radps
    peak = max(abs(tl), abs(tr))
    if peak > 1.0:
        tl, tr = tl / peak, tr / peak

    def shape(t: float, scale: float) -> float:
        if t == 0.0:
            return 0.0
        if abs(t) < min_throttle:
            t = math.copysign(min_throttle, t)
        return max(-1.0, min(1.0, t * scale))

    return shape(tl, left_scale), shape(tr, right_scale)
