"""Differential-drive kinematics and motor throttles (jetbot_driver.kinematics)."""

from __future__ import annotations

import math

import pytest

from jetbot_driver.kinematics import (
    DiffDriveGeometry,
    body_velocity,
    wheel_angular_speeds,
    wheel_speeds,
    wheel_throttles,
)

JETBOT = DiffDriveGeometry()


def test_jetbot_geometry_defaults():
    assert JETBOT.wheel_separation_m == pytest.approx(0.1016)
    assert JETBOT.wheel_diameter_m == pytest.approx(0.060325)


@pytest.mark.parametrize(("v", "w"), [(0.2, 0.0), (0.0, 1.5), (0.15, -0.8), (-0.1, 0.3)])
def test_wheel_speeds_and_body_velocity_are_inverse(v, w):
    left, right = wheel_speeds(v, w, JETBOT)
    assert body_velocity(left, right, JETBOT) == pytest.approx((v, w))


def test_turning_left_spins_the_right_wheel_faster():
    left, right = wheel_speeds(0.1, 1.0, JETBOT)
    assert right - left == pytest.approx(1.0 * 0.1016)
    wl, wr = wheel_angular_speeds(0.1, 0.0, JETBOT)
    assert wl == wr == pytest.approx(0.1 / (0.060325 / 2))


def test_throttles_scale_down_together_and_keep_the_curve():
    v, w = 0.6, 2.0  # beyond the motors at 10 rad/s per wheel
    tl, tr = wheel_throttles(v, w, JETBOT, max_wheel_speed_radps=10.0)
    assert max(abs(tl), abs(tr)) == pytest.approx(1.0)
    left, right = wheel_speeds(v, w, JETBOT)
    assert tl / tr == pytest.approx(left / right)


def test_throttle_dead_band_trim_and_zero():
    assert wheel_throttles(0.0, 0.0, JETBOT, 20.0, min_throttle=0.2) == (0.0, 0.0)
    tl, tr = wheel_throttles(0.01, 0.0, JETBOT, 20.0, min_throttle=0.2)
    assert tl == tr == pytest.approx(0.2)
    tl, tr = wheel_throttles(0.1, 0.0, JETBOT, 20.0, left_scale=-1.0, right_scale=0.9)
    base = 0.1 / (0.060325 / 2) / 20.0
    assert (tl, tr) == pytest.approx((-base, 0.9 * base))
    assert wheel_throttles(math.nan, 0.0, JETBOT, 20.0) == (0.0, 0.0)
