"""Robots that stop following their plans: reported by the watch, and the others keep clear of them.

The safety filter is off in these runs, so that what keeps the robots apart is the planners' own
handling (the filter would also hold them apart; it is tested on its own in test/jetbot_driver).
"""

from __future__ import annotations

import numpy as np
import pytest

from formation_planner.scenario import Scenario, scenario_from_dict
from formation_planner.sim import SimFault, simulate


def _column() -> Scenario:
    """A leader 0.5 m ahead of a follower, both heading for goals 4 m away."""
    return scenario_from_dict(
        {
            "name": "frozen_leader",
            "arena": {"x": [-3.0, 3.0], "y": [-1.5, 1.5]},
            "robots": [
                {"id": "a", "radius": 0.08, "start": [1.5, 0.0, 3.1416], "goal": [-2.5, 0.0]},
                {"id": "b", "radius": 0.08, "start": [2.0, 0.0, 3.1416], "goal": [-2.0, 0.0]},
            ],
            "formation": {"leader": "a"},
            "d_min": 0.2,
            "planner": {"milp": {"deterministic": True}, "ccilq": {"deterministic": True}},
            "sim": {"t_max": 12.0, "barrier": {"enabled": False}},
        }
    )


#: The leader's driver freezes with its motors stopped 2 s in (it stays where it is from then on).
FROZEN = [SimFault("a", 2.0, 60.0, 0.0, 0.0)]


def _closest(states: np.ndarray) -> float:
    """Smallest centre distance of the two robots, linear between samples (computed here)."""
    rel = states[0, :, :2] - states[1, :, :2]
    d0, d1 = rel[:-1], rel[1:]
    seg = d1 - d0
    t = np.clip(-np.sum(d0 * seg, axis=1) / np.maximum(np.sum(seg * seg, axis=1), 1e-18), 0.0, 1.0)
    return float(np.min(np.linalg.norm(d0 + t[:, None] * seg, axis=1)))


@pytest.mark.parametrize("kind", ["milp", "ccilq"])
def test_a_robot_that_stops_following_is_reported_and_kept_clear_of(kind: str) -> None:
    sc = _column()
    res = simulate(sc, kind=kind, faults=FROZEN)
    assert res.uncontrolled_seen == ("a",)
    assert _closest(res.states) >= sc.d_min - 1e-3
    # the follower did not just stop: it went round the frozen leader, towards its goal
    assert res.states[1, -1, 0] < 1.0


@pytest.mark.parametrize("kind", ["milp", "ccilq"])
def test_without_the_watch_the_follower_runs_into_the_frozen_robot(kind: str) -> None:
    """The negative control: the same fault, the planner not told, the robots come closer than d_min."""
    sc = _column()
    res = simulate(sc, kind=kind, faults=FROZEN, watch=False)
    assert res.uncontrolled_seen == ()
    assert _closest(res.states) < sc.d_min - 0.02
