"""The control-barrier safety filter: known answers, and closed loops that would collide without it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jetbot_driver.barrier import (
    BarrierSettings,
    BarrierWorld,
    Bound,
    Discs,
    ccw,
    estimate_velocity,
    filter_commands,
    polygon_distance,
)

BOX = np.array([[1.0, -0.5], [2.0, -0.5], [2.0, 0.5], [1.0, 0.5]])
S = BarrierSettings(obstacle_rate=4.0, pair_rate=4.0, obstacle_margin=0.002, pair_margin=0.002)


def _unicycle(x: np.ndarray, v: float, w: float, dt: float) -> np.ndarray:
    """Exact arc, written here independently of the package's integrator."""
    th = x[2]
    if abs(w) < 1e-12:
        return np.array([x[0] + v * dt * math.cos(th), x[1] + v * dt * math.sin(th), th])
    return np.array(
        [
            x[0] + v / w * (math.sin(th + w * dt) - math.sin(th)),
            x[1] - v / w * (math.cos(th + w * dt) - math.cos(th)),
            th + w * dt,
        ]
    )


def _box_distance(p: np.ndarray, box: tuple[float, float, float, float]) -> float:
    x0, x1, y0, y1 = box
    dx = max(x0 - p[0], 0.0, p[0] - x1)
    dy = max(y0 - p[1], 0.0, p[1] - y1)
    if dx == 0 and dy == 0:
        return -min(p[0] - x0, x1 - p[0], p[1] - y0, y1 - p[1])
    return math.hypot(dx, dy)


def test_polygon_distance_matches_the_box_formula_and_points_along_the_gradient() -> None:
    rng = np.random.default_rng(3)
    pts = rng.uniform(-1.0, 3.0, (400, 2))
    sd, g = polygon_distance(pts, BOX)
    ref = np.array([_box_distance(p, (1.0, 2.0, -0.5, 0.5)) for p in pts])
    np.testing.assert_allclose(sd, ref, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 1.0, atol=1e-12)
    step = 1e-6
    sd2, _ = polygon_distance(pts + step * g, BOX)
    outside = ref > 1e-3
    np.testing.assert_allclose((sd2 - sd)[outside] / step, 1.0, atol=1e-5)
    # clockwise input is put right
    np.testing.assert_allclose(polygon_distance(pts, ccw(BOX[::-1]))[0], ref, atol=1e-12)


def test_speed_towards_an_obstacle_is_bounded_by_alpha_h_and_away_is_free() -> None:
    world = BarrierWorld((BOX,), None, 0.2)
    h = 0.5 - 0.08 - S.obstacle_margin  # robot at x = 0.5 facing the box face at x = 1
    towards = filter_commands([[0.5, 0.0, 0.0]], [0.3], [0.7], [0.08], world, Discs.empty(), 0.0, 0.3, S)
    assert towards.v[0] == pytest.approx(min(0.3, S.obstacle_rate * h))
    far = filter_commands([[0.4, 0.0, 0.0]], [0.3], [0.0], [0.08], world, Discs.empty(), 0.0, 0.3, S)
    assert far.v[0] == pytest.approx(0.3) and far.bound[0] == Bound.NONE
    near = filter_commands([[0.9, 0.0, 0.0]], [0.3], [0.7], [0.08], world, Discs.empty(), 0.0, 0.3, S)
    h_near = 0.1 - 0.08 - S.obstacle_margin
    assert near.v[0] == pytest.approx(S.obstacle_rate * h_near)
    assert near.omega[0] == 0.7 and near.bound[0] == Bound.OBSTACLE
    away = filter_commands([[0.9, 0.0, math.pi]], [0.3], [0.0], [0.08], world, Discs.empty(), 0.0, 0.3, S)
    assert away.v[0] == pytest.approx(0.3)
    # at 45 degrees only the approach component counts
    slant = filter_commands(
        [[0.9, 0.0, math.pi / 4]], [0.3], [0.0], [0.08], world, Discs.empty(), 0.0, 0.3, S
    )
    assert slant.v[0] == pytest.approx(S.obstacle_rate * h_near / math.cos(math.pi / 4))


def test_walls_and_a_robot_already_inside_a_margin_stop_it_when_it_faces_in() -> None:
    world = BarrierWorld((BOX,), (-1.0, 3.0, -1.0, 1.0), 0.2)
    res = filter_commands([[0.92, 0.0, 0.0]], [0.2], [0.0], [0.08], world, Discs.empty(), 0.0, 0.3, S)
    assert res.v[0] == 0.0 and res.infeasible[0] and res.h_min[0] < 0
    wall = filter_commands([[2.9, 0.8, 0.0]], [0.3], [0.0], [0.08], world, Discs.empty(), 0.0, 0.3, S)
    assert wall.v[0] == pytest.approx(S.obstacle_rate * (0.1 - 0.08 - S.obstacle_margin))
    assert wall.bound[0] == Bound.WALL


def test_two_robots_head_on_share_the_approach_and_a_foreign_body_is_covered_in_full() -> None:
    world = BarrierWorld((), None, 0.2)
    poses = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, math.pi]])
    others = Discs.robots(poses[:, :2], np.zeros((2, 2)), 0.2)
    res = filter_commands(poses, [0.3, 0.3], [0.0, 0.0], [0.08, 0.08], world, others, 0.0, 0.3, S, [0, 1])
    h = 0.3 - 0.2 - S.pair_margin
    np.testing.assert_allclose(res.v, S.own_share * S.pair_rate * h)
    assert list(res.bound) == [Bound.ROBOT, Bound.ROBOT]
    # a body 2 cm beyond the margin coming at 0.2 m/s: a robot facing it can only stop; one facing away
    # must flee at >= 0.2 - alpha h; farther away, the robot facing it may still close at alpha h - 0.2
    h = 0.02
    body = Discs(
        np.array([[0.2 + S.pair_margin + h, 0.0]]),
        np.array([[-0.2, 0.0]]),
        np.array([0.2]),
        np.array([False]),
    )
    facing = filter_commands([[0.0, 0.0, 0.0]], [0.3], [0.0], [0.08], world, body, 0.0, 0.3, S)
    assert facing.v[0] == 0.0 and facing.infeasible[0] and facing.bound[0] == Bound.BODY
    fleeing = filter_commands([[0.0, 0.0, math.pi]], [0.0], [0.0], [0.08], world, body, 0.0, 0.3, S)
    assert fleeing.v[0] == pytest.approx(0.2 - S.pair_rate * h)
    far = Discs(np.array([[0.3, 0.0]]), np.array([[-0.2, 0.0]]), np.array([0.2]), np.array([False]))
    closing = filter_commands([[0.0, 0.0, 0.0]], [0.3], [0.0], [0.08], world, far, 0.0, 0.3, S)
    assert closing.v[0] == pytest.approx(S.pair_rate * (0.1 - S.pair_margin) - 0.2)


def test_a_cooperative_neighbour_approaching_beyond_its_share_is_covered() -> None:
    world = BarrierWorld((), None, 0.2)
    h = 0.3 - 0.2 - S.pair_margin
    share = S.own_share * S.pair_rate * h
    fast = Discs.robots([[0.3, 0.0]], [[-(share + 0.05), 0.0]], 0.2)  # 5 cm/s beyond its share
    res = filter_commands([[0.0, 0.0, 0.0]], [0.3], [0.0], [0.08], world, fast, 0.0, 0.3, S)
    assert res.v[0] == pytest.approx(share - 0.05)
    polite = Discs.robots([[0.3, 0.0]], [[-0.5 * share, 0.0]], 0.2)
    res = filter_commands([[0.0, 0.0, 0.0]], [0.3], [0.0], [0.08], world, polite, 0.0, 0.3, S)
    assert res.v[0] == pytest.approx(share)


@pytest.mark.parametrize("period", [0.01, 0.05])
def test_closed_loop_robot_driven_straight_at_an_obstacle_and_a_robot_stops_short(period: float) -> None:
    world = BarrierWorld((BOX,), None, 0.2)
    parked = np.array([[0.0, 1.2]])
    others = Discs.robots(parked, np.zeros((1, 2)), 0.2)
    for start, target in (([-1.0, 0.1, 0.0], "obstacle"), ([0.0, -0.5, math.pi / 2], "robot")):
        x = np.array(start)
        closest = math.inf
        for _ in range(int(8.0 / period)):
            res = filter_commands([x], [0.3], [0.0], [0.08], world, others, 0.0, 0.3, S)
            x = _unicycle(x, float(res.v[0]), float(res.omega[0]), period)
            if target == "obstacle":
                closest = min(closest, _box_distance(x[:2], (1.0, 2.0, -0.5, 0.5)) - 0.08)
            else:
                closest = min(closest, math.hypot(*(x[:2] - parked[0])) - 0.2)
        assert 0.0 <= closest < 0.01, (target, closest)  # stopped short, but it did get close
    # without the filter the same command drives into the box
    off = filter_commands(
        [[0.9, 0.1, 0.0]], [0.3], [0.0], [0.08], world, others, 0.0, 0.3, BarrierSettings(enabled=False)
    )
    assert off.v[0] == 0.3


def test_two_filtered_robots_swapping_places_never_come_closer_than_d_min() -> None:
    world = BarrierWorld((), None, 0.2)
    x = np.array([[0.0, 0.0, 0.0], [1.0, 0.02, math.pi]])
    goals = np.array([[1.0, 0.0], [0.0, 0.0]])
    closest = math.inf
    dt = 0.02
    hist: list[tuple[float, np.ndarray]] = []
    for k in range(int(10 / dt)):
        hist.append((k * dt, x[:, :2].copy()))
        hist = hist[-15:]
        vel = np.stack(
            [estimate_velocity([t for t, _ in hist], np.array([p[r] for _, p in hist])) for r in range(2)]
        )
        d = goals - x[:, :2]
        bearing = np.arctan2(d[:, 1], d[:, 0]) - x[:, 2]
        bearing = (bearing + math.pi) % (2 * math.pi) - math.pi
        v_des = np.clip(np.linalg.norm(d, axis=1), 0.0, 0.3) * np.maximum(np.cos(bearing), 0.0)
        w_des = np.clip(3.0 * bearing + 0.8, -2.0, 2.0)  # a steady turn: they spiral past each other
        others = Discs.robots(x[:, :2], vel, 0.2)
        res = filter_commands(x, v_des, w_des, [0.08, 0.08], world, others, 0.0, 0.3, S, [0, 1])
        x = np.stack([_unicycle(x[r], float(res.v[r]), float(res.omega[r]), dt) for r in range(2)])
        closest = min(closest, float(np.linalg.norm(x[0, :2] - x[1, :2])))
    assert closest >= 0.2 - 1e-4


def test_velocity_estimate_is_least_squares() -> None:
    t = np.linspace(0.0, 0.3, 10)
    p = np.stack([0.1 + 0.25 * t, -0.05 * t], axis=1)
    np.testing.assert_allclose(estimate_velocity(t, p), [0.25, -0.05], atol=1e-12)
    assert np.all(estimate_velocity([0.0], [[1.0, 1.0]]) == 0.0)
