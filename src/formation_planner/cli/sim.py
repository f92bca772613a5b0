"""``formation-sim SCENARIO.yaml --planner milp|ccilq --out DIR``: one closed-loop run with plots.

Exit codes: 0 when every goal was reached without collision, 1 when the run ended otherwise (the
report is written either way), 2 for bad input (a clear one-line message, no traceback).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

from ..exceptions import FormationError
from ..outputs import prepare_output_dir, run_view, summary_text, write_outputs
from ..planner import make_planner
from ..scenario import deterministic_scenario, load_scenario
from ..settings import PlannerKind
from ..sim import report_dict, simulate


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="formation-sim", description=__doc__.splitlines()[0])
    p.add_argument("scenario", help="scenario YAML (config/scenarios/*.yaml)")
    p.add_argument(
        "--planner",
        choices=[k.value for k in PlannerKind],
        default=None,
        help="planner kind (default: the scenario's planner.kind)",
    )
    p.add_argument(
        "--out", required=True, help="output directory for report.json, trajectories.png, animation.gif"
    )
    p.add_argument("--t-max", type=float, default=None, help="time limit of the run, s")
    p.add_argument("--pose-noise", type=float, default=None, help="measured position noise (std), m")
    p.add_argument("--process-noise", type=float, default=None, help="process noise, m/sqrt(s)")
    p.add_argument("--seed", type=int, default=None, help="noise seed")
    p.add_argument(
        "--deterministic",
        action="store_true",
        help="work limits instead of wall-clock limits in the planners: the same run on any machine",
    )
    p.add_argument("--no-gif", action="store_true", help="skip the animation")
    p.add_argument("--no-png", action="store_true", help="skip the trajectory plot")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        scen = load_scenario(args.scenario)
        prepare_output_dir(args.out)  # before the run, not after it
        over = {
            k: v
            for k, v in (
                ("t_max", args.t_max),
                ("pose_noise", args.pose_noise),
                ("process_noise", args.process_noise),
                ("seed", args.seed),
            )
            if v is not None
        }
        sim_settings = dataclasses.replace(scen.sim, **over) if over else scen.sim
        sim_settings.validate("sim")
        if args.deterministic:
            scen = deterministic_scenario(scen)
        planner = make_planner(scen, args.planner)
        res = simulate(scen, planner, settings=sim_settings, progress=not args.quiet)
        report = report_dict(res)
        write_outputs(report, run_view(res), args.out, png=not args.no_png, gif=not args.no_gif)
    except FormationError as ex:
        print(f"formation-sim: error: {ex}", file=sys.stderr)
        return 2
    print(summary_text(report))
    print(
        f"  wrote {args.out}/report.json"
        + ("" if args.no_png else ", trajectories.png")
        + ("" if args.no_gif else ", animation.gif")
    )
    s = report["summary"]
    return 0 if s["reached"] and s["collisions"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
