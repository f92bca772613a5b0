"""Known deadlocks resolve (deterministic mode), and deterministic runs repeat exactly.

Every run is judged from its raw trajectories with geometry this module computes itself (box
distances, pair distances between samples), never from the simulator's own summary.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from formation_planner.scenario import Scenario, scenario_from_dict
from formation_planner.sim import SimResult, simulate

pytestmark = pytest.mark.slow


def _scenario(d: dict[str, Any]) -> Scenario:
    d = dict(d)
    d["planner"] = {"milp": {"deterministic": True}, "ccilq": {"deterministic": True}}
    return scenario_from_dict(d)


def _box_distance(p: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray:
    """Signed distance of points (n, 2) from an axis-aligned box (x0, x1, y0, y1)."""
    x0, x1, y0, y1 = box
    dx = np.maximum.reduce([x0 - p[:, 0], np.zeros(len(p)), p[:, 0] - x1])
    dy = np.maximum.reduce([y0 - p[:, 1], np.zeros(len(p)), p[:, 1] - y1])
    out = np.hypot(dx, dy)
    inside = (dx == 0) & (dy == 0)
    depth = np.minimum.reduce([p[:, 0] - x0, x1 - p[:, 0], p[:, 1] - y0, y1 - p[:, 1]])
    return np.where(inside, -depth, out)


def _judge(res: SimResult, boxes: list[tuple[float, float, float, float]]) -> None:
    """Every robot within 0.1 m of its goal at the end, no body inside a box (1 mm), no pair closer
    than d_min - 1 mm, all recomputed here from the states (10 points per sample interval)."""
    sc = res.scenario
    X = res.states[:, :, :2]
    f = np.linspace(0.0, 1.0, 10, endpoint=False)
    dense = (
        X[:, :-1, None, :] * (1 - f)[None, None, :, None] + X[:, 1:, None, :] * f[None, None, :, None]
    ).reshape(len(X), -1, 2)
    end = X[:, -1]
    err = np.linalg.norm(end - sc.goals, axis=1)
    assert np.all(err < 0.1), f"final goal errors {np.round(err, 3)}"
    for r, rob in enumerate(sc.robots):
        for b in boxes:
            assert _box_distance(dense[r], b).min() - rob.radius > -1e-3
    for i in range(len(X)):
        for j in range(i + 1, len(X)):
            assert np.linalg.norm(dense[i] - dense[j], axis=1).min() >= sc.d_min - 1e-3


SQUARE_SWAP = {
    "name": "square_swap",
    "arena": {"x": [-2.0, 2.0], "y": [-2.0, 2.0]},
    "robots": [
        {"id": "a", "radius": 0.08, "start": [-0.8, -0.8, math.pi / 4], "goal": [0.8, 0.8]},
        {"id": "b", "radius": 0.08, "start": [0.8, -0.8, 3 * math.pi / 4], "goal": [-0.8, 0.8]},
        {"id": "c", "radius": 0.08, "start": [0.8, 0.8, -3 * math.pi / 4], "goal": [-0.8, -0.8]},
        {"id": "d", "radius": 0.08, "start": [-0.8, 0.8, -math.pi / 4], "goal": [0.8, -0.8]},
    ],
    "formation": {"leader": "a"},
    "d_min": 0.2,
    "sim": {"t_max": 90.0},
}

#: Two robots head-on in a 0.35 m corridor, 2 m long: two bodies 0.2 m apart cannot pass inside it,
#: and the walls leave no way round, so one must back out and let the other through.
CORRIDOR = {
    "name": "corridor_head_on",
    "arena": {"x": [-3.0, 3.0], "y": [-1.2, 1.2]},
    "robots": [
        {"id": "a", "radius": 0.08, "start": [-2.5, 0.0, 0.0], "goal": [2.5, 0.0]},
        {"id": "b", "radius": 0.08, "start": [2.5, 0.0, math.pi], "goal": [-2.5, 0.0]},
    ],
    "obstacles": [
        {"vertices": [[-1.0, 0.175], [1.0, 0.175], [1.0, 1.05], [-1.0, 1.05]]},
        {"vertices": [[-1.0, -1.05], [1.0, -1.05], [1.0, -0.175], [-1.0, -0.175]]},
    ],
    "formation": {"leader": "a"},
    "d_min": 0.2,
    "sim": {"t_max": 120.0},
}
CORRIDOR_BOXES = [(-1.0, 1.0, 0.175, 1.05), (-1.0, 1.0, -1.05, -0.175)]

#: A robot that must pass two robots parked at their goals across a 0.76 m strip: around them there is
#: no room (0.29 m from the wall is too close for a body 0.2 m from a parked robot), so they must move.
PARKED = {
    "name": "pass_parked",
    "arena": {"x": [-2.5, 2.5], "y": [-0.38, 0.38]},
    "robots": [
        {"id": "c", "radius": 0.08, "start": [-2.0, 0.0, 0.0], "goal": [2.0, 0.0]},
        {"id": "a", "radius": 0.08, "start": [0.0, 0.11, 0.0], "goal": [0.0, 0.11]},
        {"id": "b", "radius": 0.08, "start": [0.0, -0.11, 0.0], "goal": [0.0, -0.11]},
    ],
    "formation": {"leader": "c"},
    "d_min": 0.2,
    "sim": {"t_max": 90.0},
}


@pytest.mark.parametrize("kind", ["milp", "ccilq"])
@pytest.mark.parametrize(
    ("case", "boxes"),
    [(SQUARE_SWAP, []), (CORRIDOR, CORRIDOR_BOXES), (PARKED, [])],
    ids=["square", "corridor", "parked"],
)
def test_known_deadlocks_resolve(
    case: dict[str, Any], boxes: list[tuple[float, float, float, float]], kind: str
) -> None:
    res = simulate(_scenario(case), kind=kind)
    _judge(res, boxes)


@pytest.mark.parametrize("kind", ["milp", "ccilq"])
def test_deterministic_runs_give_identical_trajectories(kind: str) -> None:
    sc = _scenario({**SQUARE_SWAP, "sim": {"t_max": 8.0}})
    a = simulate(sc, kind=kind)
    b = simulate(sc, kind=kind)
    assert a.states.shape == b.states.shape
    assert np.array_equal(a.states, b.states)
    assert [r.status for r in a.replans] == [r.status for r in b.replans]
