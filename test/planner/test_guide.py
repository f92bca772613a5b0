"""Shortest-path guidance: known paths, batched queries, escape from margins."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_planner.geometry import ConvexPolygon
from formation_planner.guide import Router, sample_path
from formation_planner.scenario import Arena

ARENA = Arena(-3.0, 3.0, -2.0, 2.0)
BOX = ConvexPolygon.from_vertices([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])


def length(path: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def test_path_around_a_box_is_the_hand_shortest_path() -> None:
    r = Router([BOX], ARENA, clearance=0.1)
    # from (-2, 0) to (2, 0): over (or under) the inflated box corners (+-0.6, +-0.6)
    p = r.path([-2.0, 0.0], [2.0, 0.0])
    expect = 2 * math.hypot(1.4, 0.6) + 1.2
    assert length(p) == pytest.approx(expect, abs=1e-9)
    assert abs(p[1][1]) == pytest.approx(0.6) and abs(p[2][1]) == pytest.approx(0.6)


def test_visible_goal_gives_the_straight_line() -> None:
    r = Router([BOX], ARENA, clearance=0.1)
    p = r.path([-2.0, 1.0], [2.0, 1.0])
    assert len(p) == 2 and length(p) == pytest.approx(4.0)


def test_waypoints_batched_match_single_queries() -> None:
    r = Router([BOX], ARENA, clearance=0.1, bevel_angle=math.pi / 4)
    pts = np.array([[-2.0, 0.0], [-2.0, 1.5], [0.0, 1.0], [1.5, -0.2]])
    goals = np.array([[2.0, 0.0], [2.0, 0.0], [0.0, -1.0], [-1.5, 0.1]])
    t, rem = r.waypoints(pts, goals)
    for i in range(len(pts)):
        ti, ri = r.waypoints(pts[i : i + 1], goals[i])
        assert t[i] == pytest.approx(ti[0]) and rem[i] == pytest.approx(ri[0])
        assert rem[i] == pytest.approx(length(r.path(pts[i], goals[i])), abs=1e-9)


def test_start_inside_a_margin_first_leaves_it() -> None:
    r = Router([BOX], ARENA, clearance=0.1)
    p = r.path([0.55, 0.0], [2.0, 0.0])  # 0.05 m into the 0.1 m margin
    assert p[1] == pytest.approx([0.6, 0.0], abs=1e-5)
    assert p[-1] == pytest.approx([2.0, 0.0])


def test_sample_path_clamps_at_the_end() -> None:
    p = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    s = sample_path(p, np.array([0.0, 0.5, 1.5, 5.0]))
    assert s == pytest.approx(np.array([[0, 0], [0.5, 0], [1.0, 0.5], [1.0, 1.0]]))


def test_first_vertex_equals_testing_every_vertex() -> None:
    """The first vertex is searched in order of cost, stopping at the first visible one: on random
    points and goals among three bevelled obstacles (a passage between two), the geodesic lengths and
    vertices equal those of the visibility test against every vertex."""
    obstacles = [
        BOX,
        ConvexPolygon.from_vertices([[1.0, -1.5], [2.0, -1.5], [2.0, -0.1], [1.0, -0.1]]),
        ConvexPolygon.from_vertices([[1.0, 0.2], [2.0, 0.2], [2.0, 1.5], [1.0, 1.5]]),
    ]
    r = Router(obstacles, ARENA, clearance=0.1, bevel_angle=math.pi / 4)
    rng = np.random.default_rng(7)
    n = 2000
    P = np.stack([rng.uniform(-3, 3, n), rng.uniform(-2, 2, n)], axis=1)
    G = np.stack([rng.uniform(-3, 3, n), rng.uniform(-2, 2, n)], axis=1)
    best, cost = r._first_vertex(P, G)
    V = r.vertices
    Dg = np.stack([r._goal_table(g)[0] for g in G])
    vis = ~r.blocked(np.repeat(P, len(V), axis=0), np.tile(V, (n, 1))).reshape(n, len(V))
    brute = np.where(vis, np.linalg.norm(P[:, None, :] - V[None], axis=2) + Dg, np.inf)
    b_best = np.argmin(brute, axis=1)
    b_cost = brute[np.arange(n), b_best]
    fin = np.isfinite(b_cost)
    assert fin.mean() > 0.9 and np.array_equal(np.isfinite(cost), fin)
    assert np.allclose(cost[fin], b_cost[fin], atol=1e-12)
    assert np.array_equal(best[fin], b_best[fin])


def test_vertex_distances_and_successors_are_the_shortest_paths() -> None:
    """The all-pairs table (scipy's csgraph) against a Floyd-Warshall written here, on three bevelled
    obstacles: equal distances, and following the successor table from i to j adds up to them."""
    obstacles = [
        BOX,
        ConvexPolygon.from_vertices([[1.0, -1.5], [2.0, -1.5], [2.0, -0.1], [1.0, -0.1]]),
        ConvexPolygon.from_vertices([[1.0, 0.2], [2.0, 0.2], [2.0, 1.5], [1.0, 1.5]]),
    ]
    r = Router(obstacles, ARENA, clearance=0.1, bevel_angle=math.pi / 4)
    V = r.vertices
    nV = len(V)
    ii, jj = np.triu_indices(nV, 1)
    free = ~r.blocked(V[ii], V[jj])
    D = np.full((nV, nV), np.inf)
    np.fill_diagonal(D, 0.0)
    lens = np.linalg.norm(V[ii] - V[jj], axis=1)
    D[ii[free], jj[free]] = D[jj[free], ii[free]] = lens[free]
    for k in range(nV):
        D = np.minimum(D, D[:, k : k + 1] + D[k : k + 1, :])
    assert np.isfinite(D).all() and np.allclose(r._D, D, atol=1e-9)
    for i in range(nV):
        for j in range(nV):
            cur, total, hops = i, 0.0, 0
            while cur != j:
                nxt = int(r._next[cur, j])
                total += float(np.linalg.norm(V[nxt] - V[cur]))
                cur, hops = nxt, hops + 1
                assert hops <= nV
            assert total == pytest.approx(D[i, j], abs=1e-9)
