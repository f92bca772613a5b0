"""Scenario model: every shipped scenario loads; every validation error names the key and the value."""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from formation_planner.exceptions import ScenarioError
from formation_planner.scenario import load_scenario, scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "config" / "scenarios").rglob("*.yaml"))

BASE: dict[str, Any] = {
    "name": "t",
    "arena": {"x": [-3.5, 3.5], "y": [-1.5, 1.5]},
    "robots": [
        {"id": "jetbot1", "radius": 0.08, "start": [3.0, 0.41, 3.14], "goal": [-2.5, 0.41]},
        {"id": "jetbot2", "radius": 0.08, "start": [3.0, -0.14, 3.14], "goal": [-2.5, -0.14]},
    ],
    "obstacles": [{"vertices": [[1.0, -0.4], [2.0, -0.4], [2.0, 0.6], [1.0, 0.6]]}],
    "formation": {"leader": "jetbot1", "offsets": {"jetbot2": [0.0, -0.55]}},
    "weights": {"goal": 0.35, "smooth": 0.45, "ref": 0.1, "leader": 0.1},
    "limits": {"v_max": 0.3, "omega_max": 2.0},
    "d_min": 0.2,
}


def with_(path: str, value: Any) -> dict[str, Any]:
    d = copy.deepcopy(BASE)
    cur: Any = d
    keys = path.split(".")
    for k in keys[:-1]:
        cur = cur[int(k)] if k.isdigit() else cur[k]
    last = keys[-1]
    if value is DELETE:
        del cur[int(last) if last.isdigit() else last]
    else:
        cur[int(last) if last.isdigit() else last] = value
    return d


DELETE = object()


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_every_shipped_scenario_loads(path: Path) -> None:
    s = load_scenario(path)
    assert s.robots and s.d_min >= 2 * max(r.radius for r in s.robots) - 1e-12
    assert s.formation.leader in s.ids


def test_seed_scenarios_match_the_seed() -> None:
    s4 = load_scenario(ROOT / "config/scenarios/seed_4.yaml")
    assert [r.start[:2] for r in s4.robots] == [(3.0, 0.41), (3.0, -0.14), (2.5, 0.14)]
    assert [r.goal for r in s4.robots] == [(-2.5, 0.41), (-2.5, -0.14), (-3.0, 0.14)]
    boxes = [o.bounds() for o in s4.obstacles]
    assert boxes == [(1.0, 2.0, -0.4, 0.6), (-2.0, -1.0, -0.95, 0.0), (-2.0, -1.0, 0.3, 1.2)]
    # the narrow passage between obstacles 1 and 2 is 0.3 m wide
    assert boxes[2][2] - boxes[1][3] == pytest.approx(0.3)


def test_formation_offsets_default_to_the_goal_formation() -> None:
    d = copy.deepcopy(BASE)
    d["formation"] = {"leader": "jetbot1"}
    s = scenario_from_dict(d)
    assert s.formation.offsets["jetbot2"] == pytest.approx((0.0, -0.55))


def test_named_shape_places_goals_and_offsets() -> None:
    d = copy.deepcopy(BASE)
    for r in d["robots"]:
        del r["goal"]
    d["formation"] = {
        "leader": "jetbot1",
        "shape": "line",
        "spacing": 0.5,
        "centre": [-2.0, 0.0],
        "heading": 3.14159,
    }
    s = scenario_from_dict(d)
    gx = s.goals
    assert abs(float(((gx[0] - gx[1]) ** 2).sum()) ** 0.5 - 0.5) < 1e-9
    assert gx.mean(axis=0) == pytest.approx([-2.0, 0.0])


@pytest.mark.parametrize(
    ("path", "value", "needle"),
    [
        ("d_min", float("nan"), "d_min must be finite"),
        ("d_min", 0.1, "d_min 0.1 m is below two robot radii"),
        ("robots.0.start", [1.5, 0.1, 0.0], "robots\\[0\\].start.*inside obstacle 0"),
        ("robots.1.goal", [4.0, 0.0], "robots\\[1\\].goal.*outside the arena"),
        ("robots.1.goal", [-2.5, 0.35], "goals are 0.060 m apart"),
        ("robots.1.id", "jetbot1", "duplicate"),
        ("robots.1.id", "9lives", "ROS-name-safe"),
        ("robots.0.radius", -0.1, "radius must be > 0"),
        ("formation.leader", "ghost", "formation.leader 'ghost' is not a robot id"),
        ("formation.offsets", {"ghost": [0, 1]}, "unknown robot 'ghost'"),
        ("obstacles.0.vertices", [[0, 0], [1, 1], [1, 0], [0, 1]], "self-intersecting"),
        (
            "obstacles.0.vertices",
            [[-0.2, -1.4], [0.2, -1.4], [0.2, -1.0], [0.0, -1.2], [-0.2, -1.0]],
            "not convex",
        ),
        (
            "obstacles.0.vertices",
            [[0, 0], [1, float("nan")], [1, 1]],
            "obstacles\\[0\\].vertices\\[1\\]\\[1\\] must be finite",
        ),
        ("obstacles.0", {"L": [[1, 0], [0, 1]], "b": [1]}, "b must have shape"),
        ("weights.goal", -1.0, "weights.goal must be >= 0"),
        ("limits.v_max", 0.0, "limits.v_max must be > 0"),
        ("limits.speed", 1.0, "unknown key\\(s\\) \\['speed'\\]"),
        ("arena.x", [3.0, -3.0], "arena.x must be \\[min, max\\]"),
        ("planner", {"kind": "gurobi"}, "planner.kind must be one of"),
        ("planner", {"milp": {"horizon": 1}}, "planner.milp.horizon must be >= 2"),
        ("planner", {"milp": {"horizon": float("inf")}}, "planner.milp.horizon must be an integer, got inf"),
        ("sim", {"replan_period": -1}, "sim.replan_period must be > 0"),
        ("colour", "red", "unknown key\\(s\\) \\['colour'\\]"),
        ("robots", [], "robots must be a non-empty list"),
    ],
)
def test_validation_errors_name_key_and_value(path: str, value: Any, needle: str) -> None:
    with pytest.raises(ScenarioError, match=needle):
        scenario_from_dict(with_(path, value))


def test_missing_required_key() -> None:
    with pytest.raises(ScenarioError, match="missing 'start'"):
        scenario_from_dict(with_("robots.0.start", DELETE))
    with pytest.raises(ScenarioError, match="missing 'arena'"):
        scenario_from_dict(with_("arena", DELETE))


def test_bad_yaml_file_gives_a_clear_error(tmp_path: Path) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text("robots: [\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(f)
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "missing.yaml")


def test_cli_reports_a_bad_scenario_without_traceback(tmp_path: Path) -> None:
    import yaml

    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(with_("robots.0.start", [1.5, 0.1, 0.0])))
    p = subprocess.run(
        [sys.executable, "-m", "formation_planner.cli.sim", str(f), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2
    assert "inside obstacle 0" in p.stderr
    assert "Traceback" not in p.stderr
