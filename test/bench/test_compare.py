"""Side-by-side tables: verdicts against the baseline, and formation-bench with the ORCA baseline."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from formation_planner.cli.bench import main
from formation_planner.compare import arrival_verdict, compare_cases, formation_verdict, side_by_side_markdown


def test_arrival_verdicts() -> None:
    assert arrival_verdict(19.0, 20.0)[0] == "lead"
    assert arrival_verdict(20.9, 20.0) == ("par", "par +4.5 %")
    assert arrival_verdict(21.1, 20.0)[0] == "behind"
    assert arrival_verdict(None, 20.0) == ("behind", "**behind**: not reached")
    assert arrival_verdict(25.0, None)[0] == "lead"
    assert arrival_verdict(None, None)[0] is None


def test_formation_verdicts() -> None:
    assert formation_verdict(0.31, 0.61) == ("lead", "**lead** -49 %")
    assert formation_verdict(0.61, 0.31)[0] == "behind"
    assert formation_verdict(0.0004, 0.0001)[0] == "par"  # both keep the formation to the millimetre
    assert formation_verdict(None, 0.3)[0] is None


def _case(
    planner: str, name: str, arrival: float | None, ferr: float | None, collided: bool = False
) -> dict[str, Any]:
    return {
        "planner": planner,
        "name": name,
        "variant": "default",
        "robots": 3,
        "figures": {
            "reached": arrival is not None,
            "arrival_s": arrival,
            "min_obstacle_clearance_m": -0.01 if collided else 0.012,
            "min_robot_distance_m": 0.201,
            "formation_error_m": ferr,
            "compute_ms": {"median": 20.0 if planner != "orca" else 0.5, "p95": 30.0, "max": 40.0},
            "collided": collided,
            "collision": {"obstacle_segments": 3 if collided else 0, "pair_segments": 0},
        },
    }


def test_side_by_side_shows_where_we_lead_and_where_we_do_not() -> None:
    cases = [
        _case("milp", "a", 19.0, 0.30),
        _case("ccilq", "a", None, 0.50),
        _case("orca", "a", 20.0, 0.60),
        _case("milp", "b", 25.0, 0.70, collided=True),
        _case("orca", "b", 20.0, 0.60),
        _case("milp", "c", 20.5, None),
        _case("orca", "c", 20.0, None),
    ]
    s = compare_cases(cases)
    m = s["milp"]
    assert (m["scenarios"], m["reached"], m["collided"]) == (3, 3, 1)
    assert (m["arrival_lead"], m["arrival_par"], m["arrival_behind"]) == (1, 1, 1)
    assert m["arrival_ok_fraction"] == pytest.approx(2 / 3)
    assert (m["formation_scenarios"], m["formation_lead"], m["formation_behind"]) == (2, 1, 1)
    assert m["median_compute_ms"] == 20.0 and m["baseline_median_compute_ms"] == 0.5
    assert s["ccilq"]["reached"] == 0 and s["ccilq"]["arrival_behind"] == 1
    text = side_by_side_markdown(cases)
    rows = [ln for ln in text.splitlines() if ln.startswith("|")]
    assert len(rows) == 2 + 7 and len({r.count("|") for r in rows}) == 1
    a_milp, a_ccilq, a_orca, b_milp = rows[2:6]
    assert "**lead** -5.0 %" in a_milp and "**lead** -50 %" in a_milp
    assert "**NO**" in a_ccilq and "**behind**: not reached" in a_ccilq
    assert "baseline" in a_orca
    assert "**behind** +25.0 %" in b_milp and "**COLLISION**" in b_milp
    assert "par +2.5 %" in rows[7]
    assert "- **milp**: reached 3/3" in text and "within +5 %: 67 %" in text


def test_orca_benchmark_runs_the_planners_beside_the_baseline(tmp_path: Path) -> None:
    out = tmp_path / "orca.json"
    args = ["--planner", "orca", "--only", "line_1", "--compare", "milp,orca", "--json", str(out)]
    assert main([*args, "--reports", str(tmp_path / "runs"), "--quiet"]) == 0
    data = json.loads(out.read_text())
    assert [(c["planner"], c["name"]) for c in data["cases"]] == [("orca", "line_1"), ("milp", "line_1")]
    for c in data["cases"]:
        f = c["figures"]
        assert f["reached"] and not f["collided"] and f["arrival_s"] == pytest.approx(c["total_s"], abs=0.01)
        assert f["formation_error_m"] > 0 and f["min_obstacle_clearance_m"] > 0
        assert (tmp_path / "runs" / f"line_1_{c['planner']}" / "report.json").exists()
        assert (tmp_path / "runs" / f"line_1_{c['planner']}" / "trajectories.png").exists()
    assert data["comparison"]["milp"]["scenarios"] == 1
    md = out.with_suffix(".md").read_text()
    assert "## Side by side" in md
    side = md.split("## Side by side")[1].splitlines()
    assert any(r.startswith("|  | orca |") and r.count("baseline") == 2 for r in side)
    (milp_row,) = [r for r in side if r.startswith("| line_1 | milp |")]
    assert milp_row.count("lead") + milp_row.count("par") + milp_row.count("behind") == 2
    assert main(["--planner", "orca", "--only", "seed_1", "--no-compare", "--json", str(out), "--quiet"]) == 0
    assert [c["planner"] for c in json.loads(out.read_text())["cases"]] == ["orca"]
    assert "## Side by side" not in out.with_suffix(".md").read_text()
    assert main(["--planner", "orca", "--only", "nope", "--json", str(out), "--quiet"]) == 2
    assert main(["--planner", "orca", "--compare", "rrt", "--json", str(out), "--quiet"]) == 2
