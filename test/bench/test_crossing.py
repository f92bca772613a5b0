"""The random crossing generator: passages measured independently, scenarios that load, and walls that
really force the robots through the passages (a flood fill of the free space)."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest

from formation_planner.crossing import crossing_scenarios
from formation_planner.scenario import scenario_from_dict

DRAWS = crossing_scenarios(7, 40)


def _seg_point(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = min(1.0, max(0.0, float((p - a) @ ab) / float(ab @ ab)))
    return float(np.linalg.norm(p - (a + t * ab)))


def polygon_gap(P: np.ndarray, Q: np.ndarray) -> float:
    """Distance between two disjoint convex polygons: the smallest vertex-to-edge distance either way."""
    best = math.inf
    for X, Y in ((P, Q), (Q, P)):
        for v in X:
            for k in range(len(Y)):
                best = min(best, _seg_point(v, Y[k], Y[(k + 1) % len(Y)]))
    return best


def test_draws_load_and_have_3_to_6_robots_with_random_headings() -> None:
    headings = []
    for d in DRAWS:
        s = scenario_from_dict(d)
        assert 3 <= len(s.robots) <= 6
        assert s.obstacles
        headings += [r.start[2] for r in s.robots]
    assert np.ptp(headings) > 5.5  # headings over the whole circle
    assert len({d["name"] for d in DRAWS}) == len(DRAWS)
    assert crossing_scenarios(7, 40) == DRAWS  # deterministic from the seed


def test_passages_are_0_35_to_0_6_m_wide() -> None:
    widths = []
    for d in DRAWS:
        polys = [np.array(o["vertices"], dtype=float) for o in d["obstacles"]]
        near = []
        for i in range(len(polys)):
            for j in range(i + 1, len(polys)):
                g = polygon_gap(polys[i], polys[j])
                if g < 0.75:  # neighbours on one wall (two walls are at least 0.8 m apart)
                    near.append(g)
        assert near, d["name"]
        for g in near:
            assert 0.35 <= g <= 0.6, (d["name"], g)
        widths += near
    assert min(widths) < 0.4 and max(widths) > 0.55  # the whole range is drawn


def _components(  # type: ignore[type-arg]
    d: dict, radius: float, arena_margin: float, cell: float = 0.02
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Connected components of the cells where a disc of ``radius`` fits (4-connected grid), at least
    ``arena_margin`` inside the arena."""
    (x0, x1), (y0, y1) = d["arena"]["x"], d["arena"]["y"]
    xs = np.arange(x0 + cell / 2, x1, cell)
    ys = np.arange(y0 + cell / 2, y1, cell)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    free = (np.minimum(X - x0, x1 - X) >= arena_margin) & (np.minimum(Y - y0, y1 - Y) >= arena_margin)
    for o in d["obstacles"]:
        v = np.array(o["vertices"], dtype=float)  # the generator's obstacles are axis-aligned boxes
        dx = np.maximum(np.maximum(v[:, 0].min() - X, X - v[:, 0].max()), 0.0)
        dy = np.maximum(np.maximum(v[:, 1].min() - Y, Y - v[:, 1].max()), 0.0)
        free &= np.hypot(dx, dy) >= radius
    label = np.full(X.shape, -1)
    n = 0
    for i, j in zip(*np.nonzero(free), strict=True):
        if label[i, j] >= 0:
            continue
        q = deque([(i, j)])
        label[i, j] = n
        while q:
            a, b = q.popleft()
            for da, db in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                u, w = a + da, b + db
                if 0 <= u < X.shape[0] and 0 <= w < X.shape[1] and free[u, w] and label[u, w] < 0:
                    label[u, w] = n
                    q.append((u, w))
        n += 1
    return label, free, x0, y0


@pytest.mark.parametrize("k", range(8))
def test_walls_force_the_crossing_robots_through_the_passages(k: int) -> None:
    d = DRAWS[k]

    def comp(label: np.ndarray, x0: float, y0: float, p: list[float]) -> int:
        return int(label[int((p[0] - x0) / 0.02), int((p[1] - y0) / 0.02)])

    # A JetBot body (radius 0.08 m) fits through: every goal is reachable from its start.
    label, _, x0, y0 = _components(d, 0.08, 0.08)
    for r in d["robots"]:
        a, b = comp(label, x0, y0, r["start"]), comp(label, x0, y0, r["goal"])
        assert a >= 0 and a == b, (d["name"], r["id"])
    # A disc wider than the widest passage does not: at least two robots must use a passage.
    label, _, x0, y0 = _components(d, 0.31, 0.0)
    cut = [comp(label, x0, y0, r["start"]) != comp(label, x0, y0, r["goal"]) for r in d["robots"]]
    assert sum(cut) >= 2, d["name"]


def test_moving_draws_are_valid_and_really_cross() -> None:
    """Every moving draw loads, has 1-3 moving obstacles at 0.1-0.4 m/s, keeps them off the starts and
    goals, and the robots' naive motion (straight to the goal at 85 % of v_max after 1 s) runs into
    one: judged by the sweep's own geometry against where each obstacle is at every instant."""
    import numpy as np

    from formation_planner.crossing import MOVING_SPEED_MPS, moving_scenarios
    from formation_planner.metrics import ObstacleTrack, min_obstacle_clearance
    from formation_planner.scenario import scenario_from_dict

    draws = moving_scenarios(7, 12)
    assert moving_scenarios(7, 12) == draws  # deterministic
    for d in draws:
        sc = scenario_from_dict(d)
        assert 1 <= len(sc.obstacles) <= 3 and sc.dynamic
        motion = [sc.motion(k) for k in range(len(sc.obstacles))]
        speeds = [float(np.hypot(*m.velocity)) for m in motion]
        assert all(MOVING_SPEED_MPS[0] - 0.01 <= s <= MOVING_SPEED_MPS[1] + 0.01 for s in speeds)
        T = np.arange(0.0, 60.0, 0.05)
        v = 0.85 * sc.limits.v_max
        paths = []
        for r in sc.robots:
            a, b = np.array(r.start[:2]), np.array(r.goal)
            L = float(np.linalg.norm(b - a))
            s = np.clip((T - 1.0) * v, 0.0, L)
            paths.append(a + (s / L)[:, None] * (b - a))
        tracks = [ObstacleTrack(m.velocity) for m in motion]
        polys = [o.vertices for o in sc.obstacles]
        assert min_obstacle_clearance(np.stack(paths), sc.radii, polys, T, tracks) < -0.05, d["name"]
        # nobody is run over where it stands: starts and goals clear of every obstacle's whole track
        parked = np.array([[*r.start[:2]] for r in sc.robots] + [list(r.goal) for r in sc.robots])
        still = np.repeat(parked[:, None, :], len(T), axis=1)
        assert min_obstacle_clearance(still, np.full(len(parked), 0.08), polys, T, tracks) > 0.2
