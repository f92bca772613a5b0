"""People and foreign robots: ``obstacle`` markers in robots.yaml, the constant-velocity Kalman filter
(against known answers), and the tracker turning a marker moving at a known speed on rendered frames
into a moving obstacle for the planner."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from tracker_testlib import SMALL_MARKER_M, Setup

from formation_msgs_py.convert import obstacles_from_msg, obstacles_to_msg
from formation_planner.ros.live_world import LiveWorld
from formation_planner.scenario import load_scenario
from overhead_tracker.config import RobotsConfig, robots_from_mapping
from overhead_tracker.exceptions import ConfigError
from overhead_tracker.kalman import ConstantVelocityFilter, process_noise, transition
from overhead_tracker.obstacles import OBSTACLE_NS, ObstacleTracker, obstacle_updates
from overhead_tracker.render import RobotState, SceneRenderer
from overhead_tracker.settings import ObstacleFilterSettings
from overhead_tracker.tracker import Tracker

REPO_SCEN = "config/scenarios/seed_4.yaml"


def _layout(extra: dict[str, object]) -> dict[str, object]:
    return {"robots": {"jetbot1": {"marker_id": 1, "marker_size": 0.08, "marker_height": 0.1}, **extra}}


def test_obstacle_markers_in_the_robots_file() -> None:
    cfg = robots_from_mapping(
        _layout(
            {
                "person1": {
                    "kind": "obstacle",
                    "marker_id": 20,
                    "marker_size": 0.15,
                    "marker_height": 1.0,
                    "radius": 0.3,
                }
            }
        )
    )
    assert cfg.ids == ("jetbot1",)  # not a robot: no pose topic
    assert [o.robot_id for o in cfg.obstacles] == ["person1"] and cfg.obstacles[0].radius_m == 0.3
    assert cfg.robot("person1").is_obstacle and set(cfg.obstacles_by_marker()) == {20}
    bad = [
        (
            {"p": {"kind": "obstacle", "marker_id": 20, "marker_size": 0.15, "marker_height": 1.0}},
            "needs 'radius'",
        ),
        (
            {"p": {"kind": "person", "marker_id": 20, "marker_size": 0.15, "marker_height": 1.0}},
            "kind must be",
        ),
        ({"p": {"marker_id": 20, "marker_size": 0.15, "marker_height": 1.0, "radius": 0.3}}, "belongs to"),
        (
            {
                "p": {
                    "kind": "obstacle",
                    "marker_id": 1,
                    "marker_size": 0.1,
                    "marker_height": 1,
                    "radius": 0.3,
                }
            },
            "also",
        ),
        (
            {
                "p": {
                    "kind": "obstacle",
                    "marker_id": 20,
                    "marker_size": 0.1,
                    "marker_height": 1,
                    "radius": -1,
                }
            },
            "radius",
        ),
    ]
    for extra, reason in bad:
        with pytest.raises(ConfigError, match=reason):
            robots_from_mapping(_layout(extra))


def test_two_measurements_give_the_closed_form_velocity() -> None:
    """After z0 at 0 and z1 at dt: v = (z1 - z0)/dt * s / (s + 2 sz^2), s = sv^2 dt^2 + sa^2 dt^4 / 4 ...

    exactly: with P0 = diag(sz^2, sv^2) the predicted covariance is P- = F P0 F' + Q, and the velocity
    gain is P-[1, 0] / (P-[0, 0] + sz^2) (derived by hand, not with the filter's code)."""
    sa, sz, sv, dt = 0.8, 0.02, 1.5, 0.1
    f = ConstantVelocityFilter(sa, sz, sv)
    z0, z1 = np.array([1.0, -2.0]), np.array([1.03, -2.05])
    f.update(10.0, z0)
    f.update(10.0 + dt, z1)
    p00 = sz**2 + sv**2 * dt**2 + sa**2 * dt**4 / 4
    p10 = sv**2 * dt + sa**2 * dt**3 / 2
    v = p10 / (p00 + sz**2) * (z1 - z0)
    x = z0 + p00 / (p00 + sz**2) * (z1 - z0)
    assert f.velocity == pytest.approx(v, abs=1e-12)
    assert f.position == pytest.approx(x, abs=1e-12)


def test_covariance_converges_to_the_riccati_solution() -> None:
    """The filter's covariance after many steps is the steady state of the discrete Riccati equation
    (solved by scipy, independently)."""
    sa, sz, dt = 1.0, 0.01, 1 / 30
    f = ConstantVelocityFilter(sa, sz, 1.0)
    rng = np.random.default_rng(0)
    for k in range(400):
        f.update(k * dt, rng.normal(0, sz, 2))
    F, Q, H, R = transition(dt), process_noise(dt, sa), np.array([[1.0, 0.0]]), np.array([[sz**2]])
    P_pred = scipy.linalg.solve_discrete_are(F.T, H.T, Q, R)  # the predicted (a priori) covariance
    K = P_pred @ H.T / (H @ P_pred @ H.T + R)
    P_post = (np.eye(2) - K @ H) @ P_pred
    cov = f.P
    assert cov == pytest.approx(P_post, rel=1e-6)


def test_noiseless_constant_velocity_is_followed_exactly() -> None:
    f = ConstantVelocityFilter(0.5, 0.005, 2.0)
    v = np.array([0.4, -0.3])
    for k in range(200):
        t = k / 30
        f.update(t, np.array([0.5, 1.0]) + v * t)
    assert f.velocity == pytest.approx(v, abs=1e-6)
    assert f.predicted(f.t + 1.0) == pytest.approx(np.array([0.5, 1.0]) + v * (f.t + 1.0), abs=1e-6)  # type: ignore[operator]


def _with_person(small: Setup) -> RobotsConfig:
    return RobotsConfig(
        small.robots.robots,
        robots_from_mapping(
            _layout(
                {
                    "person1": {
                        "kind": "obstacle",
                        "marker_id": 20,
                        "marker_size": SMALL_MARKER_M * 1.5,
                        "marker_height": 1.0,
                        "radius": 0.3,
                    }
                }
            )
        ).obstacles,
    )


def test_a_marker_moving_at_a_known_speed_becomes_a_moving_obstacle(small: Setup) -> None:
    """A person's marker 1 m up walks at (0.45, -0.2) m/s across rendered 30 Hz frames; the tracker
    finds it, the filter gives its velocity, and the planner's world gets a disc moving at it."""
    robots = _with_person(small)
    renderer = SceneRenderer(small.camera, small.pose, small.arena, robots, seed=5)
    tracker = Tracker(small.camera, small.arena, robots, small.pose)
    follow = ObstacleTracker(robots, ObstacleFilterSettings())
    v = np.array([0.45, -0.2])
    p0 = np.array([-1.5, 0.6])
    t0_ns = 1_797_000_000_000_000_000
    last = None
    for k in range(60):  # 2 s
        t = k / 30
        p = p0 + v * t
        img = renderer.render(
            {"jetbot1": (1.0, -0.5, 0.3), "person1": RobotState(float(p[0]), float(p[1]), 0.7 + 0.1 * t, *v)}
        )
        res = tracker.process(img)
        assert "jetbot1" in res.poses and "person1" not in res.poses  # a robot's pose, not the person's
        assert set(res.obstacles) == {"person1"}, k
        stamp = t0_ns + round(t * 1e9)
        seen = {n: (o.x_m, o.y_m) for n, o in res.obstacles.items()}
        (last,) = follow.update(stamp, seen)
    assert last is not None and last.sightings == 60
    truth = p0 + v * (59 / 30)
    assert math.hypot(last.x_m - truth[0], last.y_m - truth[1]) < 0.004  # m
    assert math.hypot(last.vx_mps - v[0], last.vy_mps - v[1]) < 0.02  # m/s
    # to the planner: the topic's markers, read back, in the node's world, moving at that velocity
    ups = obstacle_updates([last], lifetime_s=1.0)
    back, errors = obstacles_from_msg(obstacles_to_msg(ups))
    assert errors == [] and back[0].name == f"{OBSTACLE_NS}/20" and back[0].label == "person1"
    world = LiveWorld(load_scenario(REPO_SCEN))
    now = last.stamp_ns * 1e-9
    world.apply(back, [], now + 0.05)
    w = world.world(now + 0.5)
    k = w.names.index(f"{OBSTACLE_NS}/20")
    assert w.velocities[k] == pytest.approx(v, abs=0.02)
    centre = w.polygons[k].vertices.mean(axis=0)
    assert centre == pytest.approx(truth + 0.5 * v, abs=0.015)  # where the person is half a second on
    assert np.min(np.linalg.norm(w.polygons[k].vertices - centre, axis=1)) >= 0.3  # contains the disc
    # unseen for longer than its lifetime: the planner forgets it
    world.expire(now + 1.01)
    assert f"{OBSTACLE_NS}/20" not in world.live
