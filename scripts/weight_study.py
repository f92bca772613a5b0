"""Reproduce the seed's weight studies (§4.2, Fig. 11–13) with the receding-horizon MILP planner.

* Fig. 11: one robot, three obstacles (seed scenario 2), w_ref* in {0.05, 0.1, 0.3, 0.5};
* Fig. 12: three robots, one obstacle (seed scenario 3), w_leader* in {0.1, 0.3, 0.5};
* Fig. 13: three robots, three obstacles (seed scenario 4), w_leader* in {0.1, 0.3, 0.5}.

A normalised weight w* = w / sum(w) is set to the studied value and the other three keep their
ratios from the seed's base (goal 0.35, smooth 0.45, ref 0.1, leader 0.1), scaled to sum to 1 - w*.
(Interpretation: the seed gives only 11d's w_ref* = 0.5 and the leader values 0.1, 0.3, 0.5; the
other w_ref* values are ours.) Our reference trajectory follows the shortest obstacle-free path,
where the seed's was the straight start-goal line (see :mod:`formation_planner.guide`).

Usage: ``python scripts/weight_study.py --out DIR``. Writes ``fig11.png``, ``fig12.png``, ``fig13.png``
(one panel per weight) and ``weights.json`` (per run: time to goals, path length, mean formation
error, mean distance from the reference, collisions) and prints a table.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from formation_planner.guide import Router, sample_path
from formation_planner.outputs import run_view
from formation_planner.plotting import plot_panels
from formation_planner.scenario import Scenario, Weights, load_scenario
from formation_planner.sim import SimResult, simulate

ROOT = Path(__file__).resolve().parents[1]
BASE = Weights()
STUDIES = [
    ("fig11", "seed_2", "ref", [0.05, 0.1, 0.3, 0.5]),
    ("fig12", "seed_3", "leader", [0.1, 0.3, 0.5]),
    ("fig13", "seed_4", "leader", [0.1, 0.3, 0.5]),
]


def weights_with(name: str, value: float) -> Weights:
    base = dataclasses.asdict(BASE)
    rest = {k: v for k, v in base.items() if k != name}
    scale = (1.0 - value) / sum(rest.values())
    return Weights(**{name: value, **{k: v * scale for k, v in rest.items()}})


def figures(res: SimResult) -> dict[str, Any]:
    s = res.scenario
    X = res.states[:, :, :2]
    length = float(np.linalg.norm(np.diff(X, axis=1), axis=2).sum(axis=1).mean())
    L = s.ids.index(s.formation.leader)
    errs = [
        np.linalg.norm(X[i] - X[L] - np.array(s.formation.offsets[rid]), axis=1).mean()
        for i, rid in enumerate(s.ids)
        if rid in s.formation.offsets
    ]
    dev = []
    for i, rob in enumerate(s.robots):
        path = Router(s.obstacles, s.arena, rob.radius + 0.02).path(rob.start[:2], rob.goal)
        ref = sample_path(
            path, np.linspace(0.0, float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()), 400)
        )
        dev.append(float(np.min(np.linalg.norm(X[i][:, None, :] - ref[None], axis=2), axis=1).mean()))
    return {
        "reached": res.reached,
        "t_end_s": round(res.t_end, 2),
        "mean_path_length_m": round(length, 3),
        "mean_formation_error_m": round(float(np.mean(errs)), 3) if errs else None,
        "mean_reference_deviation_m": round(float(np.mean(dev)), 4),
        "collisions": res.figures.collisions,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/weights", help="output directory")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    table: list[dict[str, Any]] = []
    for fig, scen_name, term, values in STUDIES:
        base: Scenario = load_scenario(ROOT / "config" / "scenarios" / f"{scen_name}.yaml")
        views = []
        for v in values:
            sc = dataclasses.replace(base, weights=weights_with(term, v))
            res = simulate(sc)
            row = {"figure": fig, "scenario": scen_name, f"w_{term}*": v, **figures(res)}
            table.append(row)
            view = dataclasses.replace(run_view(res), title=f"{fig}: {scen_name}, w_{term}* = {v}", plans=())
            views.append(view)
            print(row, flush=True)
        plot_panels(views, out / f"{fig}.png")
    (out / "weights.json").write_text(json.dumps(table, indent=1))
    print(f"wrote {out}/fig11.png, fig12.png, fig13.png, weights.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
