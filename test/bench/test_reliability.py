"""The reliability sweep: judging and aggregating runs, failures recorded not raised, the busy core,
and the CLI on a small slice (documented JSON keys)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from formation_planner import reliability
from formation_planner.cli.bench import main
from formation_planner.reliability import (
    BusyCore,
    RunSpec,
    SweepSettings,
    aggregate,
    judge_report,
    run_command,
    run_one,
    summarise,
)

ROOT = Path(__file__).resolve().parents[2]
RUN_KEYS = {
    "group",
    "scenario",
    "planner",
    "seed",
    "ok",
    "reached",
    "collided",
    "error",
    "cause",
    "arrival_s",
    "t_end_s",
    "min_obstacle_clearance_m",
    "min_robot_distance_m",
    "formation_error_m",
    "replans",
    "status_counts",
    "status_fractions",
    "solve_ms",
    "wall_s",
}
AGG_KEYS = {
    "runs",
    "ok",
    "reached",
    "reach_rate",
    "collided",
    "errors",
    "replans",
    "status_fractions",
    "fallback_fraction",
    "reactive_fraction",
    "solve_ms",
}


def _report(goal_x: float, through_box: bool, statuses: list[str]) -> dict:  # type: ignore[type-arg]
    y = 0.3 if through_box else 0.0
    return {
        "planner": "milp",
        "d_min": 0.2,
        "formation": {"leader": "a", "offsets": {}},
        "robots": [
            {
                "id": "a",
                "radius": 0.08,
                "goal": [goal_x, 0.0],
                "trajectory": [[0.0, 0.0, y, 0.0], [1.0, 1.0, y, 0.0], [2.0, 2.0, 0.0, 0.0]],
            }
        ],
        "obstacles": [[[0.9, 0.15], [1.1, 0.15], [1.1, 0.5], [0.9, 0.5]]],
        "replans": [{"t": 0.1 * k, "solve_ms": 10.0 * (k + 1), "status": s} for k, s in enumerate(statuses)],
    }


SPEC = RunSpec("shipped", "hand", "none.yaml", "milp", 1, False)


def test_judge_report_names_the_cause() -> None:
    ok = judge_report(SPEC, _report(2.0, False, ["optimal"] * 4), 0.02, 1.0)
    assert ok["ok"] and ok["reached"] and not ok["collided"] and ok["cause"] == ""
    assert set(ok) >= RUN_KEYS
    parked = judge_report(
        SPEC, _report(2.5, False, ["optimal", "fallback", "fallback", "fallback"]), 0.02, 1.0
    )
    assert not parked["ok"] and not parked["reached"]
    assert (
        "not reached in 2.0 s" in parked["cause"]
        and "500 mm" in parked["cause"]
        and "75 % of replans fallback" in parked["cause"]
    )
    hit = judge_report(SPEC, _report(2.0, True, ["optimal"]), 0.02, 1.0)
    assert hit["reached"] and hit["collided"] and not hit["ok"] and "entered an obstacle" in hit["cause"]


def test_aggregate_counts_every_status_value_and_pools_solve_times() -> None:
    runs = [
        judge_report(SPEC, _report(2.0, False, ["optimal", "reactive", "reactive", "fallback"]), 0.02, 1.0),
        judge_report(SPEC, _report(2.5, False, ["fallback", "brand_new_status"]), 0.02, 1.0),
        judge_report(
            RunSpec("crossing", "c", "c.yaml", "ccilq", 1, False), _report(2.0, True, ["optimal"]), 0.02, 1.0
        ),
    ]
    a = aggregate(runs[:2])
    assert set(a) >= AGG_KEYS
    assert a["runs"] == 2 and a["reached"] == 1 and a["reach_rate"] == 0.5 and a["ok"] == 1
    assert a["replans"] == 6
    assert a["fallback_fraction"] == pytest.approx(2 / 6) and a["reactive_fraction"] == pytest.approx(2 / 6)
    assert a["status_fractions"]["brand_new_status"] == pytest.approx(1 / 6)
    assert a["solve_ms"]["max"] == 40.0 and a["solve_ms"]["median"] == pytest.approx(20.0)
    s = summarise(runs)
    assert set(s["groups"]) == {"shipped", "crossing"}
    assert s["groups"]["shipped"]["milp"]["runs"] == 2 and s["groups"]["crossing"]["ccilq"]["collided"] == 1
    assert s["overall"]["runs"] == 3 and s["planners"]["ccilq"]["reach_rate"] == 1.0


def test_a_failing_run_is_recorded_with_its_message(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    settings = SweepSettings(planners=("milp",), run_timeout_s=60.0)
    bad = tmp_path / "bad.yaml"
    bad.write_text("robots: []\n")
    o = run_one(RunSpec("shipped", "bad", str(bad), "milp", 1, False), tmp_path / "o1", settings)
    assert not o["ok"] and o["error"].startswith("scenario:") and "arena" in o["error"]
    good = str(ROOT / "config" / "scenarios" / "seed_1.yaml")
    spec = RunSpec("shipped", "seed_1", good, "milp", 1, False)
    # a run whose process crashes
    crash = [sys.executable, "-c", "raise RuntimeError('boom in the planner')"]
    monkeypatch.setattr(reliability, "run_command", lambda *a: crash)
    o = run_one(spec, tmp_path / "o2", settings)
    assert not o["ok"] and o["error"] == "exit 1: RuntimeError: boom in the planner"
    # a run that hangs
    monkeypatch.setattr(
        reliability, "run_command", lambda *a: [sys.executable, "-c", "import time; time.sleep(30)"]
    )
    o = run_one(spec, tmp_path / "o3", SweepSettings(run_timeout_s=0.5))
    assert not o["ok"] and o["error"].startswith("timed out after")


def test_run_command_passes_noise_and_the_deterministic_hook() -> None:
    spec = RunSpec("shipped", "seed_1", "s.yaml", "ccilq", 4, False)
    cmd = run_command(spec, Path("/tmp/x"), SweepSettings(pose_noise=0.003, process_noise=0.005))
    assert cmd[1:3] == ["-m", "formation_planner.cli.sim"] and "--deterministic" not in cmd
    i = cmd.index("--seed")
    assert cmd[i : i + 6] == ["--seed", "4", "--pose-noise", "0.003", "--process-noise", "0.005"]
    assert cmd[cmd.index("--planner") + 1] == "ccilq"
    det = run_command(spec, Path("/tmp/x"), SweepSettings(deterministic=True))
    assert "--deterministic" in det
    orca = run_command(RunSpec("crossing", "c", "c.yaml", "orca", 1, False), Path("/tmp/x"), SweepSettings())
    assert orca[1:3] == ["-m", "formation_planner.baseline"] and "--planner" not in orca


def test_busy_core_runs_a_busy_loop_until_stopped() -> None:
    with BusyCore() as b:
        assert not b.running
        b.start()
        assert b.running
        pid = b.proc.pid  # type: ignore[union-attr]
        stat = Path(f"/proc/{pid}/stat")
        import time

        time.sleep(0.5)
        utime = int(stat.read_text().split()[13])  # clock ticks in user mode: it spins
        assert utime > 10
    assert not b.running and not stat.exists()  # stopped and reaped


def test_sweep_cli_on_a_slice_writes_the_documented_json(tmp_path: Path) -> None:
    out = tmp_path / "rel.json"
    args = ["--reliability", "--only", "seed_1", "--seeds", "1", "--random", "1", "--planners", "orca"]
    assert main([*args, "--moving", "1", "--json", str(out), "--quiet"]) == 0
    data = json.loads(out.read_text())
    assert set(data) == {"settings", "runs", "summary", "failures", "crossing_scenarios"}
    assert [(r["group"], r["scenario"], r["planner"]) for r in data["runs"]] == [
        ("shipped", "seed_1", "orca"),
        ("shipped_busy", "seed_1", "orca"),
        ("crossing", "cross_1_0", "orca"),
        ("moving", "moving_1_0", "orca"),
    ]
    for r in data["runs"]:
        assert set(r) >= RUN_KEYS and r["ok"] and r["error"] is None
    assert set(data["summary"]["groups"]) == {"shipped", "shipped_busy", "crossing", "moving"}
    for g in data["summary"]["groups"].values():
        assert set(g["orca"]) >= AGG_KEYS and set(g["all"]) >= AGG_KEYS
    assert data["summary"]["overall"]["reach_rate"] == 1.0 and data["failures"] == []
    assert data["settings"]["pose_noise"] == 0.003 and data["settings"]["process_noise"] > 0
    assert set(data["crossing_scenarios"]) == {"cross_1_0", "moving_1_0"}
    assert data["crossing_scenarios"]["moving_1_0"]["obstacles"][0]["velocity"]  # it moves


def test_sweep_cli_with_a_planner_and_bad_options(tmp_path: Path) -> None:
    out = tmp_path / "rel.json"
    args = [
        "--reliability",
        "--only",
        "seed_1",
        "--seeds",
        "2",
        "--random",
        "0",
        "--moving",
        "0",
        "--no-busy",
        "--planners",
        "milp",
    ]
    assert main([*args, "--json", str(out), "--quiet"]) == 0
    (run,) = json.loads(out.read_text())["runs"]
    assert run["planner"] == "milp" and run["ok"] and run["replans"] > 100
    assert math.isfinite(run["solve_ms"]["p95"]) and run["status_fractions"]
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "formation_planner.cli.bench",
            "--reliability",
            "--only",
            "nope",
            "--json",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2 and "nope" in p.stderr and "Traceback" not in p.stderr
    det = main([*args, "--deterministic", "--json", str(out), "--quiet"])
    assert det == 0
