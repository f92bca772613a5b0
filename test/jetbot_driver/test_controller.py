"""The pure tracking controller (jetbot_driver.controller) in closed loop with an exact unicycle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formation_planner.dynamics import integrate_exact
from jetbot_driver.controller import TrackingGains, VelocityLimits, reference_at, tracking_command

GAINS = TrackingGains()
LIMITS = VelocityLimits(v_max=0.3, omega_max=2.0)
CONTROL_DT = 0.05  # the driver's 20 Hz


def closed_loop(times, states, inputs, start, duration, limits=LIMITS, dt=CONTROL_DT):
    """Track the plan from ``start``; returns (tracking errors over time, commands)."""
    x = np.array([start], dtype=float)
    errors, cmds = [], []
    for k in range(int(duration / dt)):
        t = k * dt
        ref, vr, wr = reference_at(times, states, inputs, t)
        v, w = tracking_command(x[0], ref, vr, wr, GAINS, limits)
        cmds.append((v, w))
        x = integrate_exact(x, np.array([v]), np.array([w]), dt)
        ref_next, _, _ = reference_at(times, states, inputs, t + dt)
        errors.append(float(np.hypot(*(x[0, :2] - ref_next[:2]))))
    return np.array(errors), np.array(cmds), x[0]


def test_converges_on_a_straight_line_from_an_offset_start():
    dt, n, v = 0.1, 150, 0.2
    times = dt * np.arange(n + 1)
    states = np.stack([v * times, np.zeros(n + 1), np.zeros(n + 1)], axis=1)
    inputs = np.tile([v, 0.0], (n, 1))
    errors, _, _ = closed_loop(times, states, inputs, (0.0, 0.1, 0.3), duration=12.0)
    assert errors[0] > 0.05  # it starts 10 cm off the line
    assert errors[-40:].max() < 0.005  # and ends on it, on time


def test_converges_on_a_circle():
    radius, v = 0.5, 0.2
    w = v / radius
    dt, n = 0.1, 200
    times = dt * np.arange(n + 1)
    states = np.stack([radius * np.sin(w * times), radius * (1 - np.cos(w * times)), w * times], axis=1)
    inputs = np.tile([v, w], (n, 1))
    errors, cmds, _ = closed_loop(times, states, inputs, (0.0, -0.06, 0.2), duration=18.0)
    assert errors[0] > 0.04
    assert errors[-60:].max() < 0.01
    # on the circle the command settles on the feedforward
    assert np.allclose(cmds[-20:].mean(axis=0), [v, w], atol=0.02)


def test_reaches_a_point_at_rest_and_stops_there():
    times = np.array([0.0, 1.0])
    states = np.array([[0.5, 0.2, 0.0], [0.5, 0.2, 0.0]])
    inputs = np.zeros((1, 2))
    _errors, cmds, final = closed_loop(times, states, inputs, (0.0, 0.0, 0.0), duration=8.0)
    assert math.hypot(final[0] - 0.5, final[1] - 0.2) < GAINS.arrive_tolerance + 1e-3
    assert np.all(cmds[-5:] == 0.0)


def test_saturates_a_fast_plan_to_the_limits():
    dt, n, v = 0.1, 50, 1.0  # the plan asks for 1 m/s on a 0.3 m/s robot
    times = dt * np.arange(n + 1)
    states = np.stack([v * times, np.zeros(n + 1), np.zeros(n + 1)], axis=1)
    inputs = np.tile([v, 0.0], (n, 1))
    _, cmds, _ = closed_loop(times, states, inputs, (0.0, 0.0, 0.0), duration=4.0)
    assert cmds[:, 0].max() == pytest.approx(LIMITS.v_max)
    assert np.all(np.abs(cmds[:, 1]) <= LIMITS.omega_max + 1e-12)


finite = st.floats(-5.0, 5.0, allow_nan=False)
angle = st.floats(-10.0, 10.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(
    finite, finite, angle, finite, finite, angle, st.floats(-2.0, 2.0), st.floats(-5.0, 5.0), st.booleans()
)
def test_every_command_respects_the_limits(x, y, th, xr, yr, thr, v_ref, w_ref, backwards):
    lim = VelocityLimits(v_max=0.3, omega_max=2.0, v_min=-0.3 if backwards else 0.0)
    v, w = tracking_command((x, y, th), (xr, yr, thr), v_ref, w_ref, GAINS, lim)
    assert lim.v_min - 1e-12 <= v <= lim.v_max + 1e-12
    assert abs(w) <= lim.omega_max + 1e-12
