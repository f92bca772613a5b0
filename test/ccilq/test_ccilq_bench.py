"""The CCILQ benchmark's cases and case format."""

from __future__ import annotations

import json
import math

from test_ccilq_planner import small_scenario

from formation_planner.bench_ccilq import ccilq_cases, run_ccilq_case
from formation_planner.cli.bench import main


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


def test_cli_runs_each_case_with_both_planners_and_the_baseline_side_by_side(tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "bench.json"
    assert main(["--planner", "ccilq", "--only", "ccilq_line", "--json", str(out), "--quiet"]) == 0
    cases = json.loads(out.read_text())["cases"]
    assert [(c["planner"], c["name"]) for c in cases] == [
        ("ccilq", "ccilq_line"),
        ("milp", "ccilq_line"),
        ("orca", "ccilq_line"),
    ]
    for c in cases:
        assert c["reached"] and c["collisions"] == 0
    assert "converge_s" in cases[0] and "converge_s" not in cases[1]
    text = out.with_suffix(".md").read_text()
    main_table, side = text.split("## Side by side")
    rows = [line for line in main_table.splitlines() if line.startswith("|")]
    assert len(rows) == 5  # header, separator, three cases
    assert len({line.count("|") for line in rows}) == 1  # every row has the header's columns
    assert "8.0 s" in rows[2] and "| - | - | - |" in rows[3]  # the seed's figure on the CCILQ row only
    side_rows = [line for line in side.splitlines() if line.startswith("|")]
    assert len(side_rows) == 5 and side_rows[2].startswith("| ccilq_line | milp |")
    args = ["--planner", "ccilq", "--only", "ccilq_line", "--no-milp", "--json", str(out), "--quiet"]
    assert main(args) == 0
    assert [c["planner"] for c in json.loads(out.read_text())["cases"]] == ["ccilq", "orca"]
    assert main([*args, "--no-compare"]) == 0
    assert [c["planner"] for c in json.loads(out.read_text())["cases"]] == ["ccilq"]
