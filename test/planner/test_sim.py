"""Closed-loop simulation, report format, figures, and the formation-sim / formation-bench CLIs."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from formation_planner.bench import grid_scenario, run_case
from formation_planner.outputs import run_view, write_outputs
from formation_planner.scenario import load_scenario, scenario_from_dict
from formation_planner.sim import report_dict, simulate

ROOT = Path(__file__).resolve().parents[2]


def test_seed_1_reaches_its_goal_without_collision(tmp_path: Path, judge) -> None:
    s = load_scenario(ROOT / "config/scenarios/seed_1.yaml")
    res = simulate(s)
    j = judge(s, res.times, res.states)
    assert j.reached and j.safe and j.min_clearance_m > 0, j
    assert res.reached and res.figures.collisions == 0  # the run's own summary agrees
    rep = report_dict(res)
    assert set(rep) >= {"scenario", "planner", "dt", "d_min", "robots", "obstacles", "replans", "summary"}
    traj = np.array(rep["robots"][0]["trajectory"])
    assert traj.shape[1] == 4
    assert np.diff(traj[:, 0]).max() <= 0.05 + 1e-9  # samples at least every 0.05 s
    assert rep["replans"][0].keys() >= {"t", "solve_ms", "status"}
    paths = write_outputs(rep, run_view(res), tmp_path, gif=False)
    assert paths["png"].stat().st_size > 10_000
    assert json.loads(paths["report"].read_text())["summary"]["reached"] is True


def test_two_robots_swapping_places_never_come_closer_than_d_min(judge) -> None:
    s = scenario_from_dict(
        {
            "arena": {"x": [-2, 2], "y": [-1, 1]},
            "robots": [
                {"id": "a", "radius": 0.08, "start": [-1.0, 0.0, 0.0], "goal": [1.0, 0.0]},
                {"id": "b", "radius": 0.08, "start": [1.0, 0.0, math.pi], "goal": [-1.0, 0.0]},
            ],
            "sim": {"t_max": 40.0},
        }
    )
    res = simulate(s)
    j = judge(s, res.times, res.states)
    assert j.reached and j.min_pair_m >= s.d_min - 1e-3, j


def test_pose_and_process_noise_runs_stay_safe(judge) -> None:
    s = load_scenario(ROOT / "config/scenarios/line_1.yaml")
    import dataclasses

    res = simulate(s, settings=dataclasses.replace(s.sim, pose_noise=0.003, process_noise=0.005, seed=3))
    j = judge(s, res.times, res.states)
    assert j.reached and j.safe, j


@pytest.mark.slow
def test_seed_4_passes_the_narrow_passage_one_at_a_time(judge) -> None:
    s = load_scenario(ROOT / "config/scenarios/seed_4.yaml")
    res = simulate(s)
    j = judge(s, res.times, res.states)
    assert j.reached and j.safe, j
    # every robot went through the passage x in [-2, -1], 0 < y < 0.3 (or round an obstacle), and the
    # formation broke there: at some time two robots were in the passage in single file
    inside = (
        (res.states[:, :, 0] > -1.95)
        & (res.states[:, :, 0] < -1.05)
        & (res.states[:, :, 1] > 0.0)
        & (res.states[:, :, 1] < 0.3)
    )
    assert inside.any(axis=1).sum() >= 2
    both = inside.sum(axis=0) >= 2
    if both.any():
        k = int(np.flatnonzero(both)[0])
        ys = res.states[inside[:, k], k, 1]
        assert np.ptp(ys) < 0.2  # single file, not abreast


def test_formation_sim_cli_writes_all_outputs(tmp_path: Path, judge) -> None:
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "formation_planner.cli.sim",
            str(ROOT / "config/scenarios/seed_1.yaml"),
            "--planner",
            "milp",
            "--out",
            str(tmp_path),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    assert "reached all goals: yes" in p.stdout
    for f in ("report.json", "trajectories.png", "animation.gif"):
        assert (tmp_path / f).stat().st_size > 1000
    rep = json.loads((tmp_path / "report.json").read_text())
    traj = np.array([r["trajectory"] for r in rep["robots"]])  # (robots, T, [t, x, y, theta])
    j = judge(load_scenario(ROOT / "config/scenarios/seed_1.yaml"), traj[0, :, 0], traj[:, :, 1:])
    assert j.reached and j.safe, j


def test_bench_case_format_and_grid() -> None:
    s = grid_scenario(4, 3)
    assert len(s.robots) == 4 and len(s.obstacles) == 3
    assert len(grid_scenario(8, 6).robots) == 8
    c = run_case(grid_scenario(1, 1))
    assert c.keys() >= {
        "planner",
        "robots",
        "obstacles",
        "replans",
        "median_ms",
        "p95_ms",
        "max_ms",
        "total_s",
        "reached",
        "collisions",
    }
    assert c["reached"] and c["collisions"] == 0
    assert c["median_ms"] <= c["p95_ms"] <= c["max_ms"]
