"""The CCILQ benchmark's cases and case format."""

from __future__ import annotations

import json
import math

from test_ccilq_planner import small_scenario

from formation_planner.bench_ccilq import ccilq_cases, main, run_ccilq_case


def test_cases_cover_the_formations_and_the_seed_scenarios() -> None:
    names = [n for n, _ in ccilq_cases()]
    for needed in (
        "ccilq_line",
        "ccilq_triangle",
        "ccilq_diamond",
        "ccilq_square",
        "seed_1",
        "seed_2",
        "seed_3",
        "seed_4",
    ):
        assert needed in names
    robots = {n: len(s.robots) for n, s in ccilq_cases()}
    assert robots["ccilq_diamond"] == robots["ccilq_square"] == 4


def test_case_format() -> None:
    c = run_ccilq_case("small", small_scenario())
    for key in (
        "planner",
        "name",
        "robots",
        "obstacles",
        "replans",
        "median_ms",
        "p95_ms",
        "max_ms",
        "total_s",
        "reached",
        "collisions",
        "converge_s",
        "iterations",
        "wall_s",
    ):
        assert key in c
    assert c["planner"] == "ccilq" and c["robots"] == 2 and c["obstacles"] == 1
    assert c["reached"] and c["collisions"] == 0
    assert math.isfinite(c["converge_s"]) and c["converge_s"] < 5.0 and c["iterations"] >= 1
    assert len(c["converge_runs_s"]) == 3
    json.dumps(c)  # JSON-ready


def test_main_writes_the_cases_json(tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "bench.json"
    assert main(["--json", str(out), "--only", "ccilq_line", "--quiet"]) == 0
    cases = json.loads(out.read_text())["cases"]
    assert [c["name"] for c in cases] == ["ccilq_line"]
    assert cases[0]["reached"] and cases[0]["collisions"] == 0
