"""The benchmark's and the sweep's judge: figures recomputed from raw trajectories, on hand-made
trajectories with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_planner.geometry import ConvexPolygon, signed_distance
from formation_planner.metrics import (
    arrival_time,
    formation_error,
    judge_collisions,
    min_obstacle_clearance,
    min_pair_distance,
    percentiles,
    report_figures,
    segment_obstacle_clearance,
    status_fractions,
)

SQUARE = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]


@pytest.mark.parametrize(
    ("a", "b", "expected"),
    [
        ((2.0, 0.5), (3.0, 0.5), 1.0),  # beside the square
        ((-1.0, -1.0), (-1.0, 2.0), 1.0),  # parallel to a face
        ((-1.0, 0.5), (2.0, 0.5), -0.5),  # straight through the centre: half the side deep
        ((0.5, -1.0), (0.5, 0.25), -0.25),  # ends inside, 0.25 from the bottom face
        ((1.6, 0.6), (0.6, 1.6), 0.2 / math.sqrt(2)),  # passes the corner (1, 1)
        ((0.5, 0.5), (0.5, 0.5), -0.5),  # a single point at the centre
        ((1.0, -1.0), (1.0, 2.0), 0.0),  # runs along a face
    ],
)
def test_segment_obstacle_clearance_known_answers(a, b, expected) -> None:  # type: ignore[no-untyped-def]
    got = segment_obstacle_clearance(np.array([a]), np.array([b]), SQUARE)[0]
    assert got == pytest.approx(expected, abs=1e-12)
    # either orientation of the vertices gives the same answer
    assert segment_obstacle_clearance(np.array([a]), np.array([b]), SQUARE[::-1])[0] == pytest.approx(got)


def test_segment_obstacle_clearance_is_the_minimum_along_the_segment() -> None:
    """Against dense samples of the project's own signed distance (an independent implementation)."""
    rng = np.random.default_rng(4)
    poly = ConvexPolygon.from_vertices([[0.0, -0.3], [0.8, -0.1], [0.9, 0.5], [0.2, 0.7], [-0.3, 0.3]])
    A = rng.uniform(-1.5, 2.0, (300, 2))
    B = A + rng.uniform(-1.0, 1.0, (300, 2))
    got = segment_obstacle_clearance(A, B, poly.vertices)
    ts = np.linspace(0.0, 1.0, 2001)
    for s in range(len(A)):
        pts = A[s] + ts[:, None] * (B[s] - A[s])
        dense = float(signed_distance(pts, poly).min())
        assert got[s] <= dense + 1e-9  # exact minimum: never above any sample
        assert got[s] >= dense - 2e-3  # and the samples come within their spacing of it


def test_min_obstacle_clearance_subtracts_the_body_radius() -> None:
    P = np.array([[[-1.0, 1.3], [2.0, 1.3]]])  # passes 0.3 m above the square
    assert min_obstacle_clearance(P, [0.1], [SQUARE]) == pytest.approx(0.2)
    assert min_obstacle_clearance(P, [0.1], []) == math.inf


def test_min_pair_distance_catches_a_crossing_between_two_samples() -> None:
    # Two samples only: at both the robots are sqrt(2) apart, halfway they meet.
    a = [[-1.0, 0.0], [1.0, 0.0]]
    b = [[0.0, -1.0], [0.0, 1.0]]
    assert min_pair_distance(np.array([a, b])) == pytest.approx(0.0, abs=1e-12)
    # Head-on on parallel lines 0.3 m apart: closest approach 0.3 m.
    c = [[-1.0, 0.3], [1.0, 0.3]]
    d = [[1.0, 0.0], [-1.0, 0.0]]
    assert min_pair_distance(np.array([c, d])) == pytest.approx(0.3)
    assert min_pair_distance(np.array([c])) == math.inf


def test_arrival_time_is_the_first_sample_with_every_robot_in_tolerance() -> None:
    t = np.arange(6.0)
    a = np.stack([np.array([1.0, 0.5, 0.2, 0.01, 0.0, 0.0]), np.zeros(6)], axis=1)  # distance to (0, 0)
    b = np.stack([np.array([0.5, 0.3, 0.1, 0.05, 0.015, 0.0]), np.zeros(6)], axis=1)
    P = np.stack([a, b])
    assert arrival_time(t, P, [[0.0, 0.0], [0.0, 0.0]], 0.02) == 4.0
    assert arrival_time(t, P, [[0.0, 0.0], [0.0, 0.0]], 0.005) == 5.0
    assert arrival_time(t, P, [[0.0, 0.0], [3.0, 0.0]], 0.02) is None


def test_formation_error_known_answers() -> None:
    t = np.linspace(0.0, 10.0, 11)
    leader = np.stack([t * 0.1, np.zeros_like(t)], axis=1)
    off = (0.0, -0.5)
    exact = leader + off
    const = exact + np.array([0.0, 0.1])  # 0.1 m off all the time
    ramp = exact + np.stack([np.zeros_like(t), np.linspace(0.0, 0.2, 11)], axis=1)  # 0 -> 0.2 m
    assert formation_error(t, np.stack([leader, exact]), 0, {1: off}) == pytest.approx(0.0)
    assert formation_error(t, np.stack([leader, const]), 0, {1: off}) == pytest.approx(0.1)
    assert formation_error(t, np.stack([leader, ramp]), 0, {1: off}) == pytest.approx(0.1)
    # two followers, 0.1 and 0.3 m off: the mean over followers
    far = exact + np.array([0.3, 0.0])
    assert formation_error(t, np.stack([leader, const, far]), 0, {1: off, 2: off}) == pytest.approx(0.2)
    # uneven samples count by duration: 0 m for 9 s, then rising to 1 m over the last second
    t2 = np.array([0.0, 9.0, 10.0])
    L = np.zeros((3, 2))
    F = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    assert formation_error(t2, np.stack([L, F]), 0, {1: (0.0, 0.0)}) == pytest.approx(0.05)
    assert formation_error(t, np.stack([leader]), 0, {}) is None


def test_collision_rule_tolerances() -> None:
    """5 mm into an obstacle and 10 mm inside d_min are tolerated, more is a collision."""
    box = [[0.0, -1.0], [1.0, -1.0], [1.0, 1.0], [0.0, 1.0]]
    r = 0.08
    ok_body = np.array([[[-r + 0.004, 0.0], [-r + 0.004, 0.5]]])  # body 4 mm inside
    bad_body = np.array([[[-r + 0.006, 0.0], [-r + 0.006, 0.5]]])  # 6 mm
    assert not judge_collisions(ok_body, [r], [box], 0.2).collided
    j = judge_collisions(bad_body, [r], [box], 0.2)
    assert j.collided and j.obstacle_segments == 1 and j.worst_obstacle_depth_m == pytest.approx(0.006)
    assert "6.0 mm" in j.describe()
    near = np.array([[[0.0, 0.0], [0.0, 0.0]], [[0.191, 0.0], [0.191, 0.0]]])  # 9 mm inside d_min
    close = np.array([[[0.0, 0.0], [0.0, 0.0]], [[0.189, 0.0], [0.189, 0.0]]])  # 11 mm
    assert not judge_collisions(near, [r, r], [], 0.2).collided
    j = judge_collisions(close, [r, r], [], 0.2)
    assert j.collided and j.pair_segments == 1 and j.worst_pair_shortfall_m == pytest.approx(0.011)
    # a pair that meets only between two samples is caught
    cross = np.array([[[-1.0, 0.0], [1.0, 0.0]], [[0.0, -1.0], [0.0, 1.0]]])
    assert judge_collisions(cross, [r, r], [], 0.2).pair_segments == 1


def test_percentiles_and_status_fractions() -> None:
    p = percentiles(list(range(1, 101)))
    assert p["median"] == pytest.approx(50.5) and p["max"] == 100 and p["p95"] == pytest.approx(95.05)
    assert percentiles([])["median"] is None
    fr = status_fractions(["optimal", "fallback", "reactive", "optimal", "something_new"])
    assert fr == {"fallback": 0.2, "optimal": 0.4, "reactive": 0.2, "something_new": 0.2}


def _report(traj_a, traj_b, statuses, summary) -> dict:  # type: ignore[no-untyped-def]
    return {
        "scenario": "hand",
        "planner": "milp",
        "d_min": 0.2,
        "formation": {"leader": "a", "offsets": {"b": [0.0, -0.5]}},
        "robots": [
            {"id": "a", "radius": 0.08, "goal": [2.0, 0.0], "trajectory": traj_a},
            {"id": "b", "radius": 0.08, "goal": [2.0, -0.5], "trajectory": traj_b},
        ],
        "obstacles": [[[0.9, 0.15], [1.1, 0.15], [1.1, 0.5], [0.9, 0.5]]],
        "replans": [{"t": 0.1 * k, "solve_ms": float(k + 1), "status": s} for k, s in enumerate(statuses)],
        "summary": summary,
    }


def test_report_figures_ignore_the_summary() -> None:
    # Robot a drives along y = 0 (body 70 mm clear of the box's bottom at y = 0.15), b keeps 0.45 m
    # below it (50 mm short of its offset); both reach their goals at t = 2 s.
    ta = [[0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0], [2.0, 2.0, 0.0, 0.0]]
    tb = [[0.0, 0.0, -0.45, 0.0], [1.0, 1.0, -0.45, 0.0], [2.0, 2.0, -0.49, 0.0]]
    lying = {"reached": False, "collisions": 99, "min_obstacle_clearance_m": -1.0}
    f = report_figures(_report(ta, tb, ["optimal", "fallback", "reactive", "new_kind"], lying), 0.02)
    assert f.reached and f.arrival_s == 2.0 and not f.collided
    assert f.min_obstacle_clearance_m == pytest.approx(0.07)
    assert f.min_robot_distance_m == pytest.approx(0.45)
    # e = 0.05, 0.05, 0.01 at t = 0, 1, 2: trapezoid (0.05 + 0.03) / 2
    assert f.formation_error_m == pytest.approx(0.04)
    assert f.status_fractions == {"fallback": 0.25, "new_kind": 0.25, "optimal": 0.25, "reactive": 0.25}
    assert f.compute_ms["median"] == pytest.approx(2.5) and f.compute_ms["max"] == 4.0
    # a trajectory through the box collides whatever the summary says
    tc = [[0.0, 0.0, 0.3, 0.0], [1.0, 1.0, 0.3, 0.0], [2.0, 2.0, 0.0, 0.0]]
    g = report_figures(_report(tc, tb, ["optimal"], {"collisions": 0}), 0.02)
    assert g.collided and g.collision.worst_obstacle_depth_m > 0.05
    assert g.to_dict()["collided"] is True


def test_moving_and_appearing_obstacles_are_judged_where_they_truly_are() -> None:
    """A robot stands at (0.5, 0.5); a unit box starts at x in [-2, -1] and moves at +1 m/s: it runs
    over the robot between t = 1.5 and 2.5 s (the robot's centre 0.5 m deep at t = 2). The same box
    static, or appearing after it has passed, is clear."""
    t = np.linspace(0.0, 4.0, 9)
    still = np.repeat(np.array([[[0.5, 0.5]]]), 9, axis=1)
    box = [np.array([[-2.0, 0.0], [-1.0, 0.0], [-1.0, 1.0], [-2.0, 1.0]])]
    from formation_planner.metrics import ObstacleTrack

    moving = [ObstacleTrack((1.0, 0.0))]
    assert min_obstacle_clearance(still, [0.1], box) == pytest.approx(1.5 - 0.1)  # static: 1.5 m away
    assert min_obstacle_clearance(still, [0.1], box, t, moving) == pytest.approx(-0.5 - 0.1)
    assert judge_collisions(still, [0.1], box, 0.2, times=t, motion=moving).collided
    late = [ObstacleTrack((1.0, 0.0), appears=3.5)]  # at x in [1.5, 2.5] by then: 1 m clear
    assert min_obstacle_clearance(still, [0.1], box, t, late) == pytest.approx(1.0 - 0.1)
    gone = [ObstacleTrack((1.0, 0.0), disappears=1.0)]  # gone with its front at x = 0, 0.5 m short
    assert min_obstacle_clearance(still, [0.1], box, t, gone) == pytest.approx(0.5 - 0.1)
    # from a report: obstacle_motion is read
    traj = [[float(tk), 0.5, 0.5, 0.0] for tk in t]
    rep = {
        "robots": [{"id": "a", "radius": 0.1, "goal": [0.5, 0.5], "trajectory": traj}],
        "obstacles": [box[0].tolist()],
        "obstacle_motion": [{"velocity": [1.0, 0.0], "appears": 0.0, "disappears": None}],
        "d_min": 0.2,
        "formation": {"leader": "a"},
        "replans": [],
    }
    f = report_figures(rep, 0.02)
    assert f.collided and f.min_obstacle_clearance_m == pytest.approx(-0.6)
    rep["obstacle_motion"] = [{"velocity": [0.0, 0.0], "appears": 0.0, "disappears": None}]
    assert not report_figures(rep, 0.02).collided
