"""Moving and appearing obstacles, closed loop in deterministic mode, judged here from the raw
trajectories against each obstacle's true position at every instant (own geometry below, not
``sim.run_figures``/``safety``).

* the shipped crossing scenarios really cross: the robots' obstacle-free run hits each moving (or
  appearing) obstacle;
* a box on a collision course (0.2 m/s across the formation's path) is avoided by both planners,
  which reach their goals;
* an obstacle put down on top of a robot: the robot never goes deeper, backs out and goes round.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from formation_planner.ros.settings import REPO_ROOT
from formation_planner.scenario import Scenario, load_scenario, scenario_from_dict
from formation_planner.sim import simulate

SCEN_DIR = REPO_ROOT / "config" / "scenarios" / "dynamic"
MOVING = ["moving_box_01", "moving_box_02", "moving_box_03", "moving_person", "appearing_box"]


def _seg_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points p (n, 2) to segments a-b (n, 2) each."""
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=1) / np.maximum(np.sum(ab * ab, axis=1), 1e-18), 0.0, 1.0)
    return np.asarray(np.linalg.norm(p - (a + t[:, None] * ab), axis=1))


def _orient(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    return np.asarray(
        (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])
    )


def clearance_to_polygon(a: np.ndarray, b: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Smallest distance between each straight segment a[k]-b[k] (n, 2) and a convex polygon (V, 2,
    counter-clockwise); negative inside: minus the depth of the deeper end when an end is inside, 0
    when the segment only crosses it."""
    edges = list(zip(poly, np.roll(poly, -1, axis=0), strict=True))
    n = len(a)
    d = np.full(n, np.inf)
    for e0, e1 in edges:  # ends to edges, vertices to the segment
        E0, E1 = np.repeat(e0[None], n, 0), np.repeat(e1[None], n, 0)
        d = np.minimum(d, np.minimum(_seg_dist(a, E0, E1), _seg_dist(b, E0, E1)))
        d = np.minimum(d, _seg_dist(E0, a, b))
    crosses = np.zeros(n, dtype=bool)
    for e0, e1 in edges:
        crosses |= (_orient(a, b, e0) * _orient(a, b, e1) < 0) & (_orient(e0, e1, a) * _orient(e0, e1, b) < 0)

    def inside(p: np.ndarray) -> np.ndarray:
        return np.all([_orient(e0, e1, p) >= 0 for e0, e1 in edges], axis=0)

    depth_a = np.where(inside(a), -_edge_distance(a, edges), np.inf)
    depth_b = np.where(inside(b), -_edge_distance(b, edges), np.inf)
    d = np.where(crosses, 0.0, d)
    return np.asarray(np.minimum(d, np.minimum(depth_a, depth_b)))


def _edge_distance(p: np.ndarray, edges: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    n = len(p)
    return np.asarray(
        np.min(
            [_seg_dist(p, np.repeat(e0[None], n, 0), np.repeat(e1[None], n, 0)) for e0, e1 in edges], axis=0
        )
    )


def judge(scen: Scenario, times: np.ndarray, states: np.ndarray) -> float:
    """Smallest body clearance (m, negative: inside) of every robot against every obstacle where it
    truly is, over the samples' straight segments, counting a segment while its obstacle exists. In
    the obstacle's own frame both ends move linearly, so a segment is exact there."""
    best = np.inf
    for k, poly in enumerate(scen.obstacles):
        m = scen.motion(k)
        v = np.asarray(m.velocity)
        live = (times[1:] > m.appears) & (times[:-1] < m.disappears)
        if not np.any(live):
            continue
        for r, rob in enumerate(scen.robots):
            rel = states[r, :, :2] - times[:, None] * v[None, :]  # the robot seen from the obstacle
            c = clearance_to_polygon(rel[:-1][live], rel[1:][live], poly.vertices) - rob.radius
            best = min(best, float(c.min()))
    return best


def _pair_min(states: np.ndarray) -> float:
    out = np.inf
    for i, j in itertools.combinations(range(states.shape[0]), 2):
        rel = states[i, :, :2] - states[j, :, :2]
        a, b = rel[:-1], rel[1:]
        out = min(out, float(_seg_dist(np.zeros_like(a), a, b).min()))
    return out


def _deterministic(scen: Scenario) -> Scenario:
    from formation_planner.scenario import deterministic_scenario

    return deterministic_scenario(scen)


def test_the_judge_against_hand_computed_cases() -> None:
    sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    a = np.array([[-1.0, 0.5], [-1.0, -1.0], [0.5, 0.5], [-1.0, 2.0]])
    b = np.array([[2.0, 0.5], [-0.5, -1.0], [0.6, 0.5], [-1.0, 3.0]])
    got = clearance_to_polygon(a, b, sq)
    assert got == pytest.approx([0.0, np.hypot(0.5, 1.0), -0.5, np.hypot(1.0, 1.0)])  # -0.5: the deeper end
    # a box moving at 1 m/s across a robot standing at x = 0.5: met at t in [0, 1]
    scen = scenario_from_dict(
        {
            "name": "j",
            "arena": {"x": [-3, 3], "y": [-3, 3]},
            "robots": [{"id": "a", "radius": 0.1, "start": [0.5, 0.0, 0.0], "goal": [0.5, 0.0]}],
            "obstacles": [
                {"vertices": [[-1.0, -0.5], [0.0, -0.5], [0.0, 0.5], [-1.0, 0.5]], "velocity": [1.0, 0.0]}
            ],
            "d_min": 0.2,
        }
    )
    t = np.array([0.0, 0.2, 0.5, 1.0])
    still = np.repeat(np.array([[0.5, 0.0, 0.0]])[:, None, :], 4, axis=1)
    assert judge(scen, t[:2], still[:, :2]) == pytest.approx(0.5 - 0.2 - 0.1)  # front at x = 0.2 at 0.2 s
    assert judge(scen, t, still) == pytest.approx(-0.5 - 0.1)  # the box runs over it: centre 0.5 deep


@pytest.fixture(scope="module")
def free_run() -> tuple[np.ndarray, np.ndarray]:
    """The three robots of the crossing scenarios with no obstacle (MILP, deterministic)."""
    scen = load_scenario(SCEN_DIR / "moving_box_02.yaml")
    free = _deterministic(
        scenario_from_dict(
            {
                "name": "free",
                "arena": {"x": [-3.5, 3.5], "y": [-1.5, 1.5]},
                "robots": [
                    {"id": r.id, "radius": r.radius, "start": list(r.start), "goal": list(r.goal)}
                    for r in scen.robots
                ],
                "formation": {"leader": scen.formation.leader},
                "d_min": scen.d_min,
            }
        )
    )
    res = simulate(free, kind="milp")
    assert res.reached
    return res.times, res.states


@pytest.mark.slow
@pytest.mark.parametrize("name", MOVING)
def test_each_shipped_crossing_really_crosses(name: str, free_run: tuple[np.ndarray, np.ndarray]) -> None:
    scen = load_scenario(SCEN_DIR / f"{name}.yaml")
    assert scen.dynamic and [r.start for r in scen.robots] == [
        tuple(r) for r in [(-3.0, 0.0, 0.0), (-3.0, 0.55, 0.0), (-3.0, -0.55, 0.0)]
    ]
    times, states = free_run
    assert judge(scen, times, states) < -0.05, "the obstacle-free run does not meet the obstacle"


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["milp", "ccilq"])
def test_a_moving_box_on_a_collision_course_is_avoided(kind: str) -> None:
    scen = _deterministic(load_scenario(SCEN_DIR / "moving_box_02.yaml"))
    res = simulate(scen, kind=kind)
    assert res.reached
    assert judge(scen, res.times, res.states) >= -0.005  # the collision rule: at most 5 mm inside
    assert judge(scen, res.times, res.states) > 0.0  # in fact clear
    assert _pair_min(res.states) >= scen.d_min - 0.01
    # it was in the way: the run passes close to where the box truly was, not miles away
    assert judge(scen, res.times, res.states) < 0.3


def _dropped_on_robot() -> Scenario:
    """A crate put down at t = 1 s where the robot is then (its centre 2 cm inside the crate)."""
    return _deterministic(
        scenario_from_dict(
            {
                "name": "dropped_on_robot",
                "arena": {"x": [-1.0, 3.0], "y": [-1.5, 1.5]},
                "robots": [{"id": "a", "radius": 0.08, "start": [0.0, 0.0, 0.0], "goal": [2.2, 0.0]}],
                "obstacles": [
                    {
                        "name": "crate",
                        "vertices": [[0.28, -0.3], [0.68, -0.3], [0.68, 0.3], [0.28, 0.3]],
                        "appears": 1.0,
                    }
                ],
                "formation": {"leader": "a"},
                "d_min": 0.2,
                "sim": {"t_max": 25.0},
            }
        )
    )


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["milp", "ccilq"])
def test_an_obstacle_put_on_a_robot_never_gets_it_deeper(kind: str) -> None:
    scen = _dropped_on_robot()
    res = simulate(scen, kind=kind)
    crate = scen.obstacles[0].vertices
    t, xy = res.times, res.states[0, :, :2]
    after = t >= 1.0
    d = clearance_to_polygon(xy[after], xy[after], crate) - 0.08  # body clearance at each sample
    assert d[0] < -0.05  # it did land on the robot
    deeper = d[:-1] - d[1:]  # how much deeper each sample is than the one before
    assert float(np.max(np.where(d[:-1] < 0, deeper, 0.0))) <= 1e-3, "the robot went deeper"
    assert d.min() >= d[0] - 1e-3
    assert res.reached  # it backed out and went round
    assert judge(scen, res.times[t >= 8.0], res.states[:, t >= 8.0]) > 0.0  # and is clear of it then
