"""``scripts/random_sweep.py``: the draws have the properties its docstring states, and its exit status
and JSON say what the runs did."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from formation_planner.geometry import signed_distance
from formation_planner.scenario import scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]


def test_scattered_draws_keep_their_stated_clearances_and_the_exit_status_follows_the_runs(tmp_path: Path):
    out = tmp_path / "sweep.json"
    p = subprocess.run(
        [sys.executable, str(ROOT / "scripts/random_sweep.py"), "--seed", "21", "--scenarios", "2",
         "--planners", "milp", "--layout", "scattered", "--json", str(out)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert "Traceback" not in p.stderr, p.stderr
    cases = json.loads(out.read_text())
    assert len(cases) == 2
    failed = 0
    for entry in cases:
        scen = scenario_from_dict(entry["scenario"])
        radii = np.array([r.radius for r in scen.robots])
        assert np.all((radii >= 0.06 - 1e-9) & (radii <= 0.10 + 1e-9))
        assert 1.1 * 2 * radii.max() - 1e-3 <= scen.d_min <= 1.6 * 2 * radii.max() + 1e-3  # rounded to mm
        pts = np.array([r.start[:2] for r in scen.robots] + [r.goal for r in scen.robots])
        for o in scen.obstacles:
            assert signed_distance(pts, o).min() >= 0.15 + radii.max() - 1e-6
        starts, goals = pts[: len(radii)], pts[len(radii) :]
        for group in (starts, goals):
            d = np.linalg.norm(group[:, None] - group[None], axis=2) + np.eye(len(group)) * 1e9
            assert d.min() >= 0.35 - 1e-9
        c = entry["case"]
        failed += not (c["reached"] and c["collisions"] == 0)
    assert p.returncode == (1 if failed else 0), p.stdout
    assert f"2 scenarios x 1 planners: {failed} runs unreached or colliding" in p.stdout
