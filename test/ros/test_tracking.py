"""The planner's watch for robots that do not follow their plans (formation_planner.ros.tracking)."""

from __future__ import annotations

import numpy as np
import pytest

from formation_planner.ros.tracking import TrackingMonitor, UncontrolledSettings, lsq_velocity

POSE_HZ = 30.0
REPLAN_S = 0.1


def plan_from(t0: float, p: np.ndarray, v: np.ndarray, n: int = 16, dt: float = 0.2):
    times = t0 + dt * np.arange(n + 1)
    return times, p[None, :] + (times - t0)[:, None] * v[None, :]


class World:
    """One robot at 30 Hz poses and a planner replanning every 0.1 s from the measured pose."""

    def __init__(self, settings: UncontrolledSettings | None = None, noise: float = 0.0, seed: int = 0):
        self.mon = TrackingMonitor(["r"], settings)
        self.t = 100.0
        self.p = np.zeros(2)
        self.noise = noise
        self.rng = np.random.default_rng(seed)
        self.next_plan = self.t
        self.verdicts: list[tuple[float, bool, tuple[float, float]]] = []

    def run(self, seconds: float, v_robot, v_plan) -> None:
        """The robot moves at ``v_robot`` while every plan says ``v_plan`` (m/s, 2-vectors)."""
        end = self.t + seconds
        next_eval = self.t
        while self.t < end:
            self.t += 1.0 / POSE_HZ
            self.p = self.p + np.asarray(v_robot, dtype=float) / POSE_HZ
            meas = self.p + self.rng.normal(0.0, self.noise, 2) if self.noise else self.p
            self.mon.on_pose("r", self.t, float(meas[0]), float(meas[1]))
            if self.t >= self.next_plan:
                times, xy = plan_from(self.t, meas, np.asarray(v_plan, dtype=float))
                self.mon.on_plan("r", times, xy, self.t + 0.05)  # published after a 50 ms solve
                self.next_plan += REPLAN_S
            if self.t >= next_eval:
                out = self.mon.evaluate(self.t)
                if "r" in out:
                    self.verdicts.append((self.t, out["r"].uncontrolled, out["r"].velocity))
                next_eval += REPLAN_S


def test_lsq_velocity_of_a_line():
    t = np.linspace(0.0, 0.4, 13)
    xy = np.stack([1.0 + 0.25 * t, 2.0 - 0.1 * t], axis=1)
    assert lsq_velocity(t, xy) == pytest.approx((0.25, -0.1))
    assert lsq_velocity(np.array([1.0, 1.0]), np.zeros((2, 2))) == (0.0, 0.0)


def test_a_robot_following_its_plans_is_never_flagged_even_with_pose_noise():
    w = World(noise=0.003)
    w.run(5.0, [0.25, 0.0], [0.25, 0.0])
    w.run(3.0, [0.0, 0.0], [0.0, 0.0])
    assert len(w.verdicts) > 60
    assert not any(u for _, u, _ in w.verdicts)
    assert not w.mon.uncontrolled()


def test_a_robot_driving_on_when_its_plans_say_stop_is_flagged_with_its_velocity_then_cleared():
    s = UncontrolledSettings()
    w = World(s, noise=0.003)
    w.run(2.0, [0.25, 0.0], [0.25, 0.0])
    t_fault = w.t
    w.run(1.5, [0.25, 0.1], [0.0, 0.0])  # the driver died with the motors running: plans say stop
    flagged = [t for t, u, _ in w.verdicts if u]
    assert flagged, "the runaway was never flagged"
    # detected within the velocity window plus persist_s (and a tick)
    assert flagged[0] - t_fault <= s.window_s + s.persist_s + 2 * REPLAN_S
    assert all(u for t, u, _ in w.verdicts if t > flagged[0])
    v = w.mon.velocities()["r"]
    assert v == pytest.approx((0.25, 0.1), abs=0.03)  # estimated from the poses
    info = w.mon.uncontrolled()["r"].to_dict()
    assert info["since"] is not None and info["velocity_error_mps"] > s.velocity_threshold_mps
    t_back = w.t
    w.run(2.0, [0.0, 0.0], [0.0, 0.0])  # it stops where its plans are
    cleared = [t for t, u, _ in w.verdicts if t > t_back and not u]
    assert cleared and cleared[0] - t_back >= s.clear_s
    assert not w.mon.uncontrolled()


def test_a_robot_standing_while_its_plans_say_go_is_flagged():
    w = World()
    w.run(1.0, [0.0, 0.0], [0.0, 0.0])
    w.run(1.5, [0.0, 0.0], [-0.3, 0.0])  # stalled motors
    assert w.mon.uncontrolled() and w.mon.velocities()["r"] == pytest.approx((0.0, 0.0), abs=1e-9)


def test_nothing_is_judged_during_the_grace_after_a_reset_nor_for_skipped_robots():
    s = UncontrolledSettings(grace_s=1.0)
    w = World(s)
    w.run(1.0, [0.25, 0.0], [0.25, 0.0])
    w.mon.reset(w.t)
    t_reset = w.t
    w.run(2.5, [0.25, 0.0], [0.0, 0.0])
    assert all(t >= t_reset + s.grace_s for t, _, _ in w.verdicts if t > t_reset)
    assert w.mon.uncontrolled()
    assert w.mon.evaluate(w.t, skip=["r"]) == {} and not w.mon.uncontrolled()  # stale: not judged


def test_thresholds_are_a_multiple_of_the_measured_p99():
    s = UncontrolledSettings(position_error_p99_m=0.02, velocity_error_p99_mps=0.05, threshold_multiple=3.0)
    assert s.position_threshold_m == pytest.approx(0.06) and s.velocity_threshold_mps == pytest.approx(0.15)
    w = World(UncontrolledSettings(enabled=False))
    w.run(2.0, [0.25, 0.0], [0.0, 0.0])
    assert not w.verdicts


def test_motion_stop_and_commands_zero_after_on_known_samples():
    from formation_planner.ros.stops import commands_zero_after, motion_stop

    t = np.arange(0.0, 2.0, 1 / 30)
    x = np.where(t < 1.3, 0.25 * t, 0.25 * 1.3)  # drives at 0.25 m/s, stops at 1.3 s
    lat, travel = motion_stop(t, np.stack([x, np.zeros_like(t)], axis=1), 1.0)
    assert lat == pytest.approx(0.3, abs=1 / 30 + 1e-9) and travel == pytest.approx(0.075)
    assert motion_stop(t, np.stack([0.25 * t, np.zeros_like(t)], axis=1), 1.0)[0] is None
    # a gap in the samples right after the stop (lost best-effort messages): judged from later samples
    keep = (t < 1.32) | (t > 1.6)
    lat, _ = motion_stop(t[keep], np.stack([x, np.zeros_like(t)], axis=1)[keep], 1.0)
    assert lat is not None and 0.3 - 1e-9 <= lat <= 0.65
    stamps = [0.9, 1.0, 1.05, 1.1, 1.15, 1.2]
    assert commands_zero_after(stamps, [True, True, True, False, False, False], 1.0) == pytest.approx(0.1)
    assert commands_zero_after(stamps, [True, False, True, False, True, False], 1.0) == pytest.approx(0.2)
    assert commands_zero_after(stamps, [True] * 6, 1.0) is None
    assert commands_zero_after([0.5], [False], 1.0) is None
