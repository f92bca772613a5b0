"""CCILQ settings from YAML (typed, validated) and the formation scenario files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from formation_planner.config import from_mapping
from formation_planner.exceptions import ScenarioError
from formation_planner.scenario import load_scenario
from formation_planner.settings import CcilqSettings, PlannerKind, PlannerSettings

SCENARIOS = Path(__file__).resolve().parents[2] / "config" / "scenarios"


def test_defaults_and_overrides() -> None:
    s = CcilqSettings()
    assert s.horizon >= 50
    assert 0 < s.epsilon < 0.5 and 0 < s.delta < 0.5
    p = from_mapping(
        PlannerSettings, {"kind": "ccilq", "ccilq": {"horizon": 60, "line_search": [1, 0.5]}}, "planner"
    )
    assert p.kind is PlannerKind.CCILQ
    assert p.ccilq.horizon == 60 and p.ccilq.line_search == (1.0, 0.5)
    assert p.milp.horizon > 0  # the MILP settings are untouched


@pytest.mark.parametrize(
    ("mapping", "message"),
    [
        ({"epsilon": 0.5}, r"planner\.ccilq\.epsilon must be < 0\.5"),
        ({"delta": 0.0}, r"planner\.ccilq\.delta must be > 0"),
        ({"horizon": 1}, r"planner\.ccilq\.horizon must be >= 2"),
        ({"horizon": 50.5}, r"planner\.ccilq\.horizon must be an integer"),
        (
            {"time_limit": 2.0, "cold_time_limit": 1.0},
            r"time_limit \(2\.0 s\) must not exceed cold_time_limit",
        ),
        ({"line_search": [0.5, 1.0]}, r"line_search must be decreasing"),
        ({"line_search": []}, r"line_search must list at least one"),
        ({"line_search": [1.0, 1.5]}, r"line_search\[1\] must be <= 1\.0"),
        ({"warm_iterations": 50, "max_iterations": 10}, r"warm_iterations \(50\) must not exceed"),
        ({"noise_position": -0.1}, r"noise_position must be >= 0"),
        ({"qp_feedback_weights": [0.01]}, r"qp_feedback_weights must be a list of 2 values"),
        ({"osqp_rho": "fast"}, r"osqp_rho must be a number"),
        ({"no_such_key": 1}, r"unknown key\(s\) \['no_such_key'\]"),
    ],
)
def test_invalid_settings_name_the_key(mapping: dict[str, object], message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        from_mapping(PlannerSettings, {"ccilq": mapping}, "planner")


@pytest.mark.parametrize(
    ("name", "robots"), [("ccilq_line", 2), ("ccilq_triangle", 3), ("ccilq_diamond", 4), ("ccilq_square", 4)]
)
def test_formation_files_load_as_ccilq_scenarios(name: str, robots: int) -> None:
    scen = load_scenario(SCENARIOS / f"{name}.yaml")
    assert scen.planner.kind is PlannerKind.CCILQ
    assert len(scen.robots) == robots and not scen.obstacles
    travel = scen.goals - scen.starts[:, :2]
    assert np.all(travel[:, 0] < -5.0)  # from x ~ 3 to x ~ -2.5, as in the seed's other scenarios
    text = (SCENARIOS / f"{name}.yaml").read_text()
    assert "interpretation" in text.lower()  # says how the seed's figure was read


def test_square_robots_swap_sides() -> None:
    scen = load_scenario(SCENARIOS / "ccilq_square.yaml")
    mid = scen.starts[:, 1].mean()
    assert np.all(np.sign(scen.starts[:, 1] - mid) == -np.sign(scen.goals[:, 1] - mid))
