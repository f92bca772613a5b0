"""Writing a run's outputs: ``report.json``, ``trajectories.png``, ``animation.gif`` and the summary.

Entry points
------------
:func:`run_view`
    The :class:`~formation_planner.plotting.RunView` of a simulated run.
:func:`prepare_output_dir`
    Create an output directory and check that it can be written (before a long run, not after it).
:func:`write_outputs`
    Write the report and the figures into a directory.
:func:`summary_text`
    The one-screen summary printed by the entry scripts.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import OutputError
from .plotting import RunView, animate, plot_trajectories
from .sim import SimResult


def run_view(res: SimResult) -> RunView:
    scen = res.scenario
    motion = [scen.motion(k) for k in range(len(scen.obstacles))]
    return RunView(
        title=f"{scen.name} - {res.planner.value}",
        ids=scen.ids,
        radii=scen.radii,
        goals=scen.goals,
        arena=scen.arena,
        obstacles=scen.obstacles,
        times=res.times,
        states=res.states,
        leader=scen.formation.leader,
        plans=[(r.t, r.plan.states) for r in res.replans],
        obstacle_velocities=np.array([m.velocity for m in motion]).reshape(-1, 2) if scen.dynamic else None,
        obstacle_intervals=[(m.appears, m.disappears) for m in motion] if scen.dynamic else None,
    )


def prepare_output_dir(out: str | Path) -> Path:
    """Create the directory ``out`` (with its parents) and check that files can be written in it.

    Raises
    ------
    OutputError
        Naming the directory and the reason (a file in the way, no permission, a read-only disk).
    """
    d = Path(out)
    try:
        d.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".write-test-", dir=d)
        os.close(fd)
        os.unlink(probe)
    except OSError as ex:
        raise OutputError(f"cannot write into the output directory {d}: {ex.strerror or ex}") from None
    return d


def write_outputs(
    report: dict[str, Any], view: RunView | None, out: str | Path, png: bool = True, gif: bool = True
) -> dict[str, Path]:
    """Write ``report.json`` and (when a view is given) the PNG and GIF into ``out``; return their paths.

    Raises
    ------
    OutputError
        When the directory or a file cannot be written.
    """
    d = prepare_output_dir(out)
    paths: dict[str, Path] = {}
    p = d / "report.json"
    try:
        p.write_text(json.dumps(report, indent=1))
        paths["report"] = p
        if view is not None and png:
            paths["png"] = plot_trajectories(view, d / "trajectories.png")
        if view is not None and gif:
            paths["gif"] = animate(view, d / "animation.gif")
    except OSError as ex:
        raise OutputError(f"cannot write the outputs into {d}: {ex.strerror or ex}") from None
    return paths


def summary_text(report: dict[str, Any]) -> str:
    """A one-screen summary of a report."""
    s = report["summary"]
    ms = s.get("solve_ms", {})
    lines = [
        f"scenario {report['scenario']}  planner {report['planner']}  robots {len(report['robots'])}  "
        f"obstacles {len(report['obstacles'])}",
        f"  reached all goals: {'yes' if s['reached'] else 'NO'}  at t = {s['t_end_s']:.1f} s"
        f"  (largest final error {s['max_final_goal_error_m'] * 1000:.1f} mm)",
        f"  min obstacle clearance {fmt_m(s['min_obstacle_clearance_m'])}  min robot distance "
        f"{fmt_m(s['min_robot_distance_m'])} (d_min {report['d_min']:.3f} m)  collisions {s['collisions']}",
    ]
    if ms.get("median") is not None:
        lines.append(
            f"  replans {s['replans']}: solve median {ms['median']:.1f} ms, p95 {ms['p95']:.1f} ms, "
            f"max {ms['max']:.1f} ms   statuses {s.get('status_counts', {})}"
        )
    return "\n".join(lines)


def fmt_m(v: float | None) -> str:
    return "n/a" if v is None else f"{v * 1000:.1f} mm"
