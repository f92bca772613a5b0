"""Unicycle trajectory tracking for a time-stamped plan (pure: numbers in, numbers out).

Entry points
------------
:func:`tracking_command`
    Kanayama's tracking law (Kanayama et al., 1990) with the plan's feedforward, switching to point
    stabilisation when the reference is at rest; output saturated to the robot's limits.
:class:`TrackingGains`
    Gains and tolerances (from ``config/`` YAML, see :func:`formation_planner.config.from_mapping`).
:func:`reference_at`
    Reference pose and feedforward inputs of a plan given as arrays at a time.

Kanayama's law, with the error in the robot frame ``e = R(-theta) (p_ref - p)`` and
``e_theta = wrap(theta_ref - theta)``::

    v     = v_ref cos(e_theta) + k_x e_x
    omega = omega_ref + v_ref (k_y e_y + k_theta sin(e_theta))

is asymptotically stable for ``k_x, k_y, k_theta > 0`` and a reference that keeps moving. At rest
(``|v_ref| < v_rest``) the lateral error cannot be corrected that way (a unicycle cannot slide), so the
robot turns towards the reference point and drives to it (``v = k_rho rho cos(alpha)``,
``omega = k_alpha alpha``). Inside ``arrive_tolerance`` of the point it stays put and follows the
planned heading (``omega = omega_ref + k_alpha e_theta``: a plan that turns on the spot), stopping
completely once the heading error is within ``heading_tolerance`` and the plan does not turn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def _g(default: float, **meta: float) -> float:
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class TrackingGains:
    """Gains of :func:`tracking_command`.

    Attributes
    ----------
    k_x : float
        Along-track gain, 1/s.
    k_y : float
        Cross-track gain, 1/m^2.
    k_theta : float
        Heading gain, 1/m.
    k_rho : float
        Point-stabilisation speed gain, 1/s.
    k_alpha : float
        Point-stabilisation turn gain, 1/s.
    v_rest : float
        Below this reference speed the reference counts as at rest, m/s.
    arrive_tolerance : float
        At rest, closer than this to the reference the robot stops, m.
    turn_in_place : float
        At rest, a bearing error above this turns on the spot before driving, rad.
    heading_tolerance : float
        At rest on the reference point, a heading error below this needs no correction, rad.
    """

    k_x: float = _g(2.0, gt=0.0)
    k_y: float = _g(40.0, gt=0.0)
    k_theta: float = _g(6.0, gt=0.0)
    k_rho: float = _g(1.5, gt=0.0)
    k_alpha: float = _g(3.0, gt=0.0)
    v_rest: float = _g(0.002, ge=0.0)
    arrive_tolerance: float = _g(0.01, gt=0.0)
    turn_in_place: float = _g(0.5, gt=0.0)
    heading_tolerance: float = _g(0.05, gt=0.0)


@dataclass(frozen=True)
class VelocityLimits:
    """Command limits: ``v_min <= v <= v_max`` (m/s), ``|omega| <= omega_max`` (rad/s)."""

    v_max: float = _g(0.3, gt=0.0)
    omega_max: float = _g(2.0, gt=0.0)
    v_min: float = _g(0.0, le=0.0)


def wrap(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def saturate(v: float, omega: float, limits: VelocityLimits) -> tuple[float, float]:
    """Clip ``v`` and ``omega`` to the limits, scaling both to keep the path curvature when ``v`` clips."""
    if v > limits.v_max or v < limits.v_min:
        vc = min(max(v, limits.v_min), limits.v_max)
        if v != 0:
            omega = omega * vc / v
        v = vc
    omega = min(max(omega, -limits.omega_max), limits.omega_max)
    return float(v), float(omega)


def tracking_command(
    pose: FloatArray | tuple[float, float, float],
    ref: FloatArray | tuple[float, float, float],
    v_ref: float,
    omega_ref: float,
    gains: TrackingGains,
    limits: VelocityLimits,
) -> tuple[float, float]:
    """Velocity command ``(v, omega)`` (m/s, rad/s) that tracks ``ref`` from ``pose``.

    Parameters
    ----------
    pose, ref : (x, y, theta)
        Measured and reference poses, metres and radians.
    v_ref, omega_ref : float
        Feedforward inputs of the reference, m/s and rad/s.
    gains : TrackingGains
    limits : VelocityLimits
    """
    x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
    xr, yr, thr = float(ref[0]), float(ref[1]), float(ref[2])
    dx, dy = xr - x, yr - y
    if abs(v_ref) < gains.v_rest:
        rho = math.hypot(dx, dy)
        if rho < gains.arrive_tolerance:
            eth = wrap(thr - th)
            if abs(omega_ref) < 1e-6 and abs(eth) < gains.heading_tolerance:
                return 0.0, 0.0
            return saturate(0.0, omega_ref + gains.k_alpha * eth, limits)
        alpha = wrap(math.atan2(dy, dx) - th)
        if limits.v_min < 0 and abs(alpha) > math.pi / 2:  # closer to drive backwards
            alpha = wrap(alpha + math.pi)
            v = -gains.k_rho * rho * math.cos(alpha)
        else:
            v = gains.k_rho * rho * max(math.cos(alpha), 0.0)
        if abs(alpha) > gains.turn_in_place:
            v = 0.0
        return saturate(v, gains.k_alpha * alpha, limits)
    c, s = math.cos(th), math.sin(th)
    ex = c * dx + s * dy
    ey = -s * dx + c * dy
    eth = wrap(thr - th)
    v = v_ref * math.cos(eth) + gains.k_x * ex
    omega = omega_ref + v_ref * (gains.k_y * ey + gains.k_theta * math.sin(eth))
    return saturate(v, omega, limits)


def reference_at(
    times: FloatArray, states: FloatArray, inputs: FloatArray, t: float
) -> tuple[FloatArray, float, float]:
    """Reference pose (3,), ``v_ref`` and ``omega_ref`` of one robot's plan at time ``t``.

    Parameters
    ----------
    times : ndarray, shape (N+1,)
        Sample times, s (increasing).
    states : ndarray, shape (N+1, 3)
        Planned poses.
    inputs : ndarray, shape (N, 2)
        Planned ``(v, omega)`` held over each step (zero after the last sample).

    Before the first sample the reference is the first pose; after the last it is the last pose at
    rest. Between samples poses are interpolated linearly (headings along the shorter arc).
    """
    n = len(times)
    if n == 0:
        raise ValueError("a plan needs at least one sample")
    if t <= times[0]:
        return (
            np.asarray(states[0], dtype=float).copy(),
            float(inputs[0, 0]) if len(inputs) else 0.0,
            (float(inputs[0, 1]) if len(inputs) else 0.0),
        )
    if t >= times[-1] or n == 1:
        return np.asarray(states[-1], dtype=float).copy(), 0.0, 0.0
    k = int(np.searchsorted(times, t, side="right") - 1)
    k = min(max(k, 0), n - 2)
    f = (t - times[k]) / (times[k + 1] - times[k])
    a, b = states[k], states[k + 1]
    th = a[2] + f * wrap(float(b[2] - a[2]))
    pose = np.array([a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), th])
    return pose, float(inputs[k, 0]), float(inputs[k, 1])
