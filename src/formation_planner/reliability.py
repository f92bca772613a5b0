"""The reliability sweep (``formation-bench --reliability --json F``): do the planners always arrive
and never collide?

Groups of runs (:func:`plan_runs`):

``shipped``
    every ``config/scenarios/*.yaml`` and ``dynamic/*.yaml`` x each planner x each seed, with pose noise
    (3 mm) and process noise (5 mm/sqrt(s));
``shipped_busy``
    the same while another process keeps one core busy (:class:`BusyCore`), as on a base station that
    also runs the camera;
``crossing``
    random crossing scenarios (:mod:`formation_planner.crossing`: 3-6 robots, random headings and
    goals, passages 0.35-0.6 m) x each planner, same noise, the first seed;
``moving``
    random scenarios with 1-3 moving boxes or discs (0.1-0.4 m/s) timed to cross the robots' ways
    (:func:`formation_planner.crossing.moving_scenario`: 2-5 robots) x each planner, same noise, the
    first seed; judged against where each obstacle is at every instant.

Every run is its own process: ``formation-sim`` (``python -m formation_planner.cli.sim``) for the
planners, ``python -m formation_planner.baseline`` for the ORCA baseline, each writing a
``report.json``. A run that crashes, times out or writes no report is a failure with its message,
not a crash of the sweep. Each report is judged here from its raw trajectories
(:func:`formation_planner.metrics.report_figures`): reached (every robot within the scenario's goal
tolerance), collision (a body more than 5 mm inside an obstacle, or a pair more than 10 mm inside
``d_min``), the replans' status fractions (every status value, known or not: ``fallback``,
``reactive``...) and solve times.

Entry points
------------
:class:`SweepSettings`, :func:`plan_runs`, :func:`run_one`, :func:`judge_report`, :func:`summarise`,
:func:`run_sweep`, :class:`BusyCore`.

JSON (``--json F``)::

    {"settings": {...}, "runs": [run...], "summary": {"groups": {group: {planner: agg, "all": agg}},
     "planners": {planner: agg}, "overall": agg}, "failures": [run...],
     "crossing_scenarios": {name: scenario mapping}}   # the crossing and the moving draws

    run = {"group", "scenario", "planner", "seed", "ok", "reached", "collided", "error", "cause",
           "arrival_s", "t_end_s", "min_obstacle_clearance_m", "min_robot_distance_m",
           "formation_error_m", "replans", "status_counts", "status_fractions", "solve_ms", "wall_s"}
    agg = {"runs", "ok", "reached", "reach_rate", "collided", "errors", "replans",
           "status_fractions", "fallback_fraction", "reactive_fraction", "solve_ms"}

``ok`` is reached without collision; ``error`` is the message of a run that gave no report;
``solve_ms`` is ``{"median", "p95", "max", "mean"}`` over every replan of the run (or the group).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from .exceptions import FormationError
from .metrics import percentiles, report_figures, status_fractions

GROUP_SHIPPED = "shipped"
GROUP_BUSY = "shipped_busy"
GROUP_CROSSING = "crossing"
GROUP_MOVING = "moving"
PLANNERS = ("milp", "ccilq", "orca")


@dataclass(frozen=True)
class SweepSettings:
    """What the sweep runs.

    Attributes
    ----------
    planners : tuple of str
        ``milp``, ``ccilq`` (the default pair) and optionally ``orca`` (the baseline).
    seeds : tuple of int
        Noise seeds of the shipped groups (the crossing group uses the first).
    only : tuple of str or None
        Only these shipped scenarios (file stems); None: all of them.
    random : int
        Number of random crossing scenarios.
    random_seed : int
        Seed of the crossing generator.
    moving : int
        Number of random scenarios with moving obstacles.
    moving_seed : int
        Seed of their generator.
    busy : bool
        Also run the shipped group with one core kept busy.
    pose_noise : float
        Measured position noise, m (std).
    process_noise : float
        Process noise, m/sqrt(s).
    deterministic : bool
        Pass ``--deterministic`` to ``formation-sim`` (work limits instead of wall-clock limits).
    run_timeout_s : float
        A run still going after this long is stopped and recorded as a failure, s.
    """

    planners: tuple[str, ...] = ("milp", "ccilq")
    seeds: tuple[int, ...] = (1, 2, 3, 4, 5)
    only: tuple[str, ...] | None = None
    random: int = 100
    random_seed: int = 1
    moving: int = 20
    moving_seed: int = 1
    busy: bool = True
    pose_noise: float = 0.003
    process_noise: float = 0.005
    deterministic: bool = False
    run_timeout_s: float = 900.0

    def validate(self) -> None:
        bad = [p for p in self.planners if p not in PLANNERS]
        if bad or not self.planners:
            raise FormationError(f"--planners must name some of {list(PLANNERS)}, got {list(self.planners)}")
        if not self.seeds:
            raise FormationError("--seeds needs at least one seed")
        if self.random < 0:
            raise FormationError(f"--random must be >= 0, got {self.random}")
        if self.moving < 0:
            raise FormationError(f"--moving must be >= 0, got {self.moving}")


@dataclass(frozen=True)
class RunSpec:
    """One run of the sweep."""

    group: str
    scenario: str
    path: str  # the scenario YAML
    planner: str
    seed: int
    busy: bool


def shipped_scenario_files(directory: Path, only: Sequence[str] | None = None) -> list[Path]:
    """``directory/*.yaml`` and ``directory/dynamic/*.yaml`` (the changing-world scenarios: moving
    and appearing obstacles) sorted, or only the stems in ``only``.

    Raises
    ------
    FormationError
        When a name in ``only`` has no file (the message lists the known ones).
    """
    files = sorted(directory.glob("*.yaml")) + sorted((directory / "dynamic").glob("*.yaml"))
    if only is None:
        return files
    stems = {f.stem: f for f in files}
    missing = [n for n in only if n not in stems]
    if missing:
        raise FormationError(f"--only: no scenario {missing} in {directory}; known: {sorted(stems)}")
    return [stems[n] for n in only]


def plan_runs(
    settings: SweepSettings, scenario_dir: Path, work_dir: Path
) -> tuple[list[RunSpec], dict[str, dict[str, Any]]]:
    """Every run of the sweep, in order (shipped, shipped_busy, crossing, moving), and the random
    scenarios (written as YAML files into ``work_dir``)."""
    from .crossing import crossing_scenarios, moving_scenarios

    files = shipped_scenario_files(scenario_dir, settings.only)
    runs: list[RunSpec] = []
    groups = [(GROUP_SHIPPED, False)] + ([(GROUP_BUSY, True)] if settings.busy else [])
    for group, busy in groups:
        for f in files:
            for p in settings.planners:
                for s in settings.seeds:
                    runs.append(RunSpec(group, f.stem, str(f), p, s, busy))
    crossing: dict[str, dict[str, Any]] = {}
    drawn = (
        (GROUP_CROSSING, "crossing", settings.random, crossing_scenarios, settings.random_seed),
        (GROUP_MOVING, "moving", settings.moving, moving_scenarios, settings.moving_seed),
    )
    for group, folder, count, draw, seed in drawn:
        if not count:
            continue
        d = work_dir / folder
        d.mkdir(parents=True, exist_ok=True)
        for data in draw(seed, count):
            path = d / f"{data['name']}.yaml"
            path.write_text(yaml.safe_dump(data, sort_keys=False))
            crossing[data["name"]] = data
            for p in settings.planners:
                runs.append(RunSpec(group, data["name"], str(path), p, settings.seeds[0], False))
    return runs, crossing


def run_command(spec: RunSpec, out: Path, settings: SweepSettings) -> list[str]:
    """The command line of one run (its own Python process)."""
    module = "formation_planner.baseline" if spec.planner == "orca" else "formation_planner.cli.sim"
    cmd = [sys.executable, "-m", module, spec.path, "--out", str(out), "--no-gif", "--no-png", "--quiet"]
    if spec.planner != "orca":
        cmd += ["--planner", spec.planner]
        if settings.deterministic:
            cmd.append("--deterministic")
    cmd += ["--seed", str(spec.seed), "--pose-noise", str(settings.pose_noise)]
    cmd += ["--process-noise", str(settings.process_noise)]
    return cmd


def _base_outcome(spec: RunSpec) -> dict[str, Any]:
    return {
        "group": spec.group,
        "scenario": spec.scenario,
        "planner": spec.planner,
        "seed": spec.seed,
        "busy": spec.busy,
        "ok": False,
        "reached": False,
        "collided": False,
        "error": None,
        "cause": "",
    }


def judge_report(
    spec: RunSpec, report: dict[str, Any], goal_tolerance: float, wall_s: float
) -> dict[str, Any]:
    """The outcome of a run from its report (pure: raw trajectories and replans only).

    The ``cause`` of a failure names what went wrong: not reached (with the largest final distance
    from a goal and the replans' dominant status), and any collision with its depth.
    """
    out = _base_outcome(spec)
    fig = report_figures(report, goal_tolerance)
    causes = []
    if not fig.reached:
        top = max(fig.status_fractions.items(), key=lambda kv: kv[1], default=("-", 0.0))
        causes.append(
            f"not reached in {fig.t_end_s:.1f} s (a robot {fig.final_goal_error_m * 1e3:.0f} mm from its "
            f"goal; {top[1] * 100:.0f} % of replans {top[0]})"
        )
    if fig.collided:
        causes.append(fig.collision.describe())
    out.update(
        {
            "ok": fig.reached and not fig.collided,
            "reached": fig.reached,
            "collided": fig.collided,
            "cause": "; ".join(causes),
            "arrival_s": fig.arrival_s,
            "t_end_s": fig.t_end_s,
            "min_obstacle_clearance_m": fig.min_obstacle_clearance_m,
            "min_robot_distance_m": fig.min_robot_distance_m,
            "formation_error_m": fig.formation_error_m,
            "replans": fig.replans,
            "status_counts": fig.status_counts,
            "status_fractions": fig.status_fractions,
            "solve_ms": fig.compute_ms,
            "wall_s": round(wall_s, 2),
            "_solve_ms": [float(r["solve_ms"]) for r in report.get("replans") or []],
        }
    )
    return out


def _tail(text: str, n: int = 300) -> str:
    lines = [ln for ln in (text or "").strip().splitlines() if ln.strip()]
    return (lines[-1] if lines else "")[-n:]


def run_one(spec: RunSpec, out: Path, settings: SweepSettings) -> dict[str, Any]:
    """Run ``spec`` in its own process, writing into ``out``, and judge it; never raises for a failed
    run (its ``error`` says what happened)."""
    from .ros.demo import die_with_parent
    from .scenario import load_scenario

    t0 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    try:
        goal_tolerance = load_scenario(spec.path).sim.goal_tolerance
    except FormationError as ex:
        o = _base_outcome(spec)
        o.update(error=f"scenario: {ex}", cause=f"scenario: {ex}", wall_s=0.0)
        return o
    try:
        p = subprocess.run(
            run_command(spec, out, settings),
            capture_output=True,
            text=True,
            timeout=settings.run_timeout_s,
            preexec_fn=die_with_parent,
        )
    except subprocess.TimeoutExpired:
        o = _base_outcome(spec)
        msg = f"timed out after {settings.run_timeout_s:.0f} s"
        o.update(error=msg, cause=msg, wall_s=round(time.perf_counter() - t0, 2))
        return o
    wall = time.perf_counter() - t0
    report_path = out / "report.json"
    if p.returncode not in (0, 1) or not report_path.exists():
        o = _base_outcome(spec)
        msg = f"exit {p.returncode}: {_tail(p.stderr) or _tail(p.stdout) or 'no output'}"
        o.update(error=msg, cause=msg, wall_s=round(wall, 2))
        return o
    try:
        return judge_report(spec, json.loads(report_path.read_text()), goal_tolerance, wall)
    except (ValueError, KeyError, TypeError, FormationError) as ex:
        o = _base_outcome(spec)
        o.update(error=f"bad report: {ex}", cause=f"bad report: {ex}", wall_s=round(wall, 2))
        return o


def aggregate(outcomes: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Reach rate, collisions, failures, status fractions and solve-time percentiles of some runs
    (fractions are over all their replans)."""
    n = len(outcomes)
    statuses: list[str] = []
    for o in outcomes:
        for k, v in (o.get("status_counts") or {}).items():
            statuses += [k] * int(v)
    ms = [x for o in outcomes for x in o.get("_solve_ms", [])]
    fr = status_fractions(statuses)
    reached = sum(bool(o["reached"]) for o in outcomes)
    return {
        "runs": n,
        "ok": sum(bool(o["ok"]) for o in outcomes),
        "reached": reached,
        "reach_rate": reached / n if n else None,
        "collided": sum(bool(o["collided"]) for o in outcomes),
        "errors": sum(o.get("error") is not None for o in outcomes),
        "replans": len(statuses),
        "status_fractions": fr,
        "fallback_fraction": fr.get("fallback", 0.0),
        "reactive_fraction": fr.get("reactive", 0.0),
        "solve_ms": percentiles(ms),
    }


def summarise(outcomes: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Aggregates per group and planner, per group, per planner, and overall."""
    groups: dict[str, dict[str, Any]] = {}
    for g in dict.fromkeys(o["group"] for o in outcomes):
        sub = [o for o in outcomes if o["group"] == g]
        groups[g] = {
            p: aggregate([o for o in sub if o["planner"] == p])
            for p in dict.fromkeys(o["planner"] for o in sub)
        }
        groups[g]["all"] = aggregate(sub)
    planners = {
        p: aggregate([o for o in outcomes if o["planner"] == p])
        for p in dict.fromkeys(o["planner"] for o in outcomes)
    }
    return {"groups": groups, "planners": planners, "overall": aggregate(outcomes)}


def _fmt_m(v: float | None) -> str:
    return "-" if v is None else f"{v * 1e3:.1f} mm"


def run_line(o: dict[str, Any]) -> str:
    """One printed line per run."""
    verdict = "ok  " if o["ok"] else "FAIL"
    head = f"{verdict} {o['group']:<12} {o['scenario']:<16} {o['planner']:<5} seed {o['seed']}"
    if o.get("error") is not None:
        return f"{head}: {o['error']}"
    fr = o.get("status_fractions") or {}
    ms = o.get("solve_ms") or {}
    arr = "-" if o.get("arrival_s") is None else f"{o['arrival_s']:.1f} s"
    return (
        f"{head}: arrival {arr}, clearance {_fmt_m(o.get('min_obstacle_clearance_m'))}, pair "
        f"{_fmt_m(o.get('min_robot_distance_m'))}, fallback {fr.get('fallback', 0.0) * 100:.1f} %, reactive "
        f"{fr.get('reactive', 0.0) * 100:.1f} %, solve p95 {ms.get('p95') or 0:.1f} "
        f"max {ms.get('max') or 0:.1f} ms" + (f" [{o['cause']}]" if o.get("cause") else "")
    )


def summary_lines(summary: dict[str, Any]) -> list[str]:
    """The printed summary: one line per group and planner, then per planner and overall."""

    def line(label: str, a: dict[str, Any]) -> str:
        ms = a["solve_ms"]
        rate = "-" if a["reach_rate"] is None else f"{a['reach_rate'] * 100:.1f} %"
        sm = "-" if ms["median"] is None else f"{ms['median']:.1f} / {ms['p95']:.1f} / {ms['max']:.1f} ms"
        return (
            f"{label:<28} runs {a['runs']:>4}  reached {a['reached']:>4} ({rate})  collided {a['collided']}  "
            f"errors {a['errors']}  fallback {a['fallback_fraction'] * 100:.1f} %  reactive "
            f"{a['reactive_fraction'] * 100:.1f} %  solve median/p95/max {sm}"
        )

    out = []
    for g, per in summary["groups"].items():
        for p, a in per.items():
            if p != "all":
                out.append(line(f"{g} / {p}", a))
    for p, a in summary["planners"].items():
        out.append(line(f"all groups / {p}", a))
    out.append(line("overall", summary["overall"]))
    return out


class BusyCore:
    """Keeps one core busy with another process (a busy loop) between :meth:`start` and :meth:`stop`.

    The process is this sweep's own child: :meth:`stop` (also on leaving the context) ends it by its
    pid, and it exits by itself if the sweep dies.
    """

    _LOOP = (
        "import os\np = os.getppid()\nwhile os.getppid() == p:\n    for _ in range(1000000):\n        pass\n"
    )

    def __init__(self) -> None:
        self.proc: subprocess.Popen[bytes] | None = None

    @property
    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def start(self) -> None:
        from .ros.demo import die_with_parent

        if self.proc is None:
            self.proc = subprocess.Popen([sys.executable, "-c", self._LOOP], preexec_fn=die_with_parent)

    def __enter__(self) -> BusyCore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def stop(self) -> None:
        if self.proc is None:
            return
        self.proc.terminate()
        try:
            self.proc.wait(5.0)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.proc = None


def _run_dir(root: Path, spec: RunSpec) -> Path:
    return root / spec.group / f"{spec.scenario}_{spec.planner}_s{spec.seed}"


@dataclass
class SweepResult:
    """What :func:`run_sweep` returns (and writes as JSON)."""

    settings: SweepSettings
    outcomes: list[dict[str, Any]]
    crossing: dict[str, dict[str, Any]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        runs = [{k: v for k, v in o.items() if not k.startswith("_")} for o in self.outcomes]
        return {
            "settings": asdict(self.settings),
            "runs": runs,
            "summary": summarise(self.outcomes),
            "failures": [r for r in runs if not r["ok"]],
            "crossing_scenarios": self.crossing,
        }


def run_sweep(
    settings: SweepSettings,
    scenario_dir: Path,
    keep: Path | None = None,
    failures_dir: Path | None = None,
    echo: Callable[[str], None] = print,
) -> SweepResult:
    """Run every run of ``settings`` one after the other, printing one line per run.

    Parameters
    ----------
    keep : Path, optional
        Keep every run's ``report.json`` under ``keep/<group>/<scenario>_<planner>_s<seed>/``
        (default: a temporary directory, removed at the end).
    failures_dir : Path, optional
        Copy the reports of failed runs there (so a failure can be looked at after the sweep).
    """
    settings.validate()
    tmp = None if keep is not None else Path(tempfile.mkdtemp(prefix="formation-reliability-"))
    root = keep if keep is not None else tmp
    assert root is not None
    try:
        runs, crossing = plan_runs(settings, scenario_dir, root)
        echo(f"reliability sweep: {len(runs)} runs ({', '.join(settings.planners)}), reports under {root}")
        outcomes: list[dict[str, Any]] = []
        with BusyCore() as busy:
            for spec in runs:
                if spec.busy:
                    busy.start()
                else:
                    busy.stop()
                d = _run_dir(root, spec)
                o = run_one(spec, d, settings)
                outcomes.append(o)
                echo(run_line(o))
                if not o["ok"] and failures_dir is not None and (d / "report.json").exists():
                    dst = _run_dir(failures_dir, spec)
                    dst.mkdir(parents=True, exist_ok=True)
                    shutil.copy(d / "report.json", dst / "report.json")
        return SweepResult(settings, outcomes, crossing)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
