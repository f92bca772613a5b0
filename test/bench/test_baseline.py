"""The ORCA baseline: its tracking law, and closed-loop runs judged by independent geometry."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from formation_planner.baseline import (
    OrcaSettings,
    baseline_report_dict,
    baseline_run_view,
    orca_radii,
    simulate_orca,
    track_velocity,
)
from formation_planner.metrics import report_figures
from formation_planner.outputs import write_outputs
from formation_planner.scenario import Limits, scenario_from_dict
from formation_planner.sim import report_dict, simulate

LIM = Limits(v_max=0.3, omega_max=2.0, v_min=0.0)


def test_track_velocity_known_answers() -> None:
    assert track_velocity(0.0, np.array([0.2, 0.0]), LIM, 4.0) == pytest.approx((0.2, 0.0))
    # 30 degrees to the left: drive at |u| cos 30, turn at 4 * pi / 6 (clipped to 2 rad/s)
    u = 0.2 * np.array([math.cos(math.pi / 6), math.sin(math.pi / 6)])
    assert track_velocity(0.0, u, LIM, 4.0) == pytest.approx((0.2 * math.cos(math.pi / 6), 2.0))
    assert track_velocity(0.0, u, LIM, 1.0) == pytest.approx((0.2 * math.cos(math.pi / 6), math.pi / 6))
    # straight behind, no reverse allowed: turn on the spot
    v, w = track_velocity(0.0, np.array([-0.2, 1e-9]), LIM, 4.0)
    assert v == 0.0 and abs(w) == 2.0
    # with reverse allowed: back up, no turn
    v, w = track_velocity(0.0, np.array([-0.2, 0.0]), Limits(0.3, 2.0, -0.1), 4.0)
    assert v == pytest.approx(-0.1) and w == pytest.approx(0.0, abs=1e-12)
    # over the speed limit, and a negligible velocity
    assert track_velocity(math.pi / 2, np.array([0.0, 0.5]), LIM, 4.0) == pytest.approx((0.3, 0.0))
    assert track_velocity(1.0, np.array([1e-4, 0.0]), LIM, 4.0) == (0.0, 0.0)


def _dense(states: np.ndarray, sub: int = 10) -> np.ndarray:
    """Positions (R, K, 2) linearly interpolated between samples (independent of the metrics module)."""
    P = states[:, :, :2]
    f = np.linspace(0.0, 1.0, sub, endpoint=False)
    d = P[:, :-1, None, :] + f[None, None, :, None] * (P[:, 1:] - P[:, :-1])[:, :, None, :]
    return np.concatenate([d.reshape(P.shape[0], -1, 2), P[:, -1:]], axis=1)


def _check_limits(res, lim: Limits) -> None:  # type: ignore[no-untyped-def]
    """Speeds and turn rates between samples within the unicycle's limits (from the raw states)."""
    dt = np.diff(res.times)
    speed = np.linalg.norm(np.diff(res.states[:, :, :2], axis=1), axis=2) / dt
    turn = np.abs(np.diff(res.states[:, :, 2], axis=1)) / dt
    assert speed.max() <= lim.v_max + 1e-6
    assert turn.max() <= lim.omega_max + 1e-6


def swap_scenario() -> dict:  # type: ignore[type-arg]
    return {
        "name": "swap",
        "arena": {"x": [-2, 2], "y": [-1, 1]},
        "robots": [
            {"id": "a", "radius": 0.08, "start": [-1.0, 0.0, 0.0], "goal": [1.0, 0.0]},
            {"id": "b", "radius": 0.08, "start": [1.0, 0.0, math.pi], "goal": [-1.0, 0.0]},
        ],
        "sim": {"t_max": 40.0},
    }


def test_orca_swaps_two_robots_head_on_without_breaking_d_min(tmp_path: Path) -> None:
    s = scenario_from_dict(swap_scenario())
    res = simulate_orca(s)
    assert res.reached and res.t_end < 20.0
    D = _dense(res.states)
    gap = float(np.linalg.norm(D[0] - D[1], axis=1).min())
    assert s.d_min - 0.010 <= gap < 0.3  # they pass close (no detour), within the collision rule
    end = np.linalg.norm(res.states[:, -1, :2] - s.goals, axis=1)
    assert end.max() < s.sim.goal_tolerance
    _check_limits(res, s.limits)
    # the report has the simulator's layout and goes through the project's outputs
    rep = baseline_report_dict(res)
    assert rep["planner"] == "orca" and set(rep) >= set(
        report_dict(simulate(scenario_from_dict(swap_scenario())))
    )
    fig = report_figures(rep, s.sim.goal_tolerance)
    assert fig.reached and fig.min_robot_distance_m == pytest.approx(gap, abs=2e-3)
    paths = write_outputs(rep, baseline_run_view(res), tmp_path)
    assert paths["png"].stat().st_size > 10_000 and paths["gif"].stat().st_size > 10_000
    assert json.loads(paths["report"].read_text())["robots"][0]["orca_radius"] == pytest.approx(0.105)


def test_orca_goes_round_an_obstacle_with_clearance() -> None:
    box = [[-0.3, -0.4], [0.3, -0.4], [0.3, 0.4], [-0.3, 0.4]]
    data = {
        "name": "one_box",
        "arena": {"x": [-2, 2], "y": [-1, 1]},
        "robots": [{"id": "a", "radius": 0.08, "start": [-1.5, 0.05, 0.0], "goal": [1.5, 0.0]}],
        "obstacles": [{"vertices": box}],
    }
    s = scenario_from_dict(data)
    res = simulate_orca(s)
    assert res.reached
    D = _dense(res.states)[0]
    # body clearance from the box, recomputed here: distance to an axis-aligned box
    dx = np.maximum(np.abs(D[:, 0]) - 0.3, 0.0)
    dy = np.maximum(np.abs(D[:, 1]) - 0.4, 0.0)
    inside = (np.abs(D[:, 0]) < 0.3) & (np.abs(D[:, 1]) < 0.4)
    assert not inside.any()
    clearance = float(np.hypot(dx, dy).min()) - 0.08
    assert clearance > 0.0
    assert np.abs(D[:, 1]).max() > 0.4  # it went round, not through
    _check_limits(res, s.limits)


def test_orca_radius_is_the_separation_rule_plus_the_margin() -> None:
    data = swap_scenario()
    data["d_min"] = 0.3
    data["robots"][0]["radius"] = 0.06
    s = scenario_from_dict(data)
    assert orca_radii(s, 0.0) == pytest.approx([0.15, 0.15])
    assert orca_radii(s, OrcaSettings().radius_margin) == pytest.approx([0.155, 0.155])


def test_orca_keeps_the_simulators_time_limit() -> None:
    data = swap_scenario()
    data["sim"] = {"t_max": 2.0}
    res = simulate_orca(scenario_from_dict(data))
    assert not res.reached and res.t_end == pytest.approx(2.0)


def test_orca_single_run_entry_writes_a_report_and_rejects_bad_input(tmp_path: Path) -> None:
    scen = tmp_path / "swap.yaml"
    scen.write_text(json.dumps(swap_scenario()))  # JSON is YAML
    cmd = [sys.executable, "-m", "formation_planner.baseline", str(scen), "--out", str(tmp_path / "o")]
    p = subprocess.run(
        [*cmd, "--no-gif", "--no-png", "--seed", "3", "--pose-noise", "0.003"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr
    rep = json.loads((tmp_path / "o" / "report.json").read_text())
    assert rep["planner"] == "orca" and rep["summary"]["reached"]
    bad = tmp_path / "bad.yaml"
    bad.write_text("arena: {x: [0, 1]}\n")
    p = subprocess.run(
        [sys.executable, "-m", "formation_planner.baseline", str(bad), "--out", str(tmp_path / "b")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2 and "Traceback" not in p.stderr and "arena" in p.stderr
