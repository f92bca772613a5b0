"""``formation-bench --planner milp|ccilq|orca --json FILE``: closed-loop benchmark, planners beside the
ORCA baseline; ``formation-bench --reliability --json FILE``: the reliability sweep.

Without ``--robots``/``--obstacles`` the MILP benchmark runs the seed's Fig. 14 grid (robots 1–4 x
obstacles 1–3) plus the scale row (8 robots, 6 obstacles); ``--ablation`` adds the 4 x 3 case under each
speed-up of the MILP planner in turn. The CCILQ benchmark runs the seed's four formations and
obstacle scenarios (see :mod:`formation_planner.bench_ccilq`); the ORCA benchmark
(:mod:`formation_planner.baseline`) runs every shipped scenario (``config/scenarios/*.yaml``).
Every scenario of a benchmark also runs with the other methods of ``--compare`` (default: MILP, CCILQ
and ORCA; ``--no-compare`` for the named planner alone, ``--no-milp`` to drop the MILP), in the same
invocation, so that the side-by-side table (:mod:`formation_planner.compare`) compares like with
like. Writes the JSON cases, a Markdown table (the planner's timings beside the seed's published
figures, then the side-by-side section) and for the MILP a heat map PNG (same stem as the JSON file);
``--reports DIR`` also writes each run's ``report.json`` and ``trajectories.png`` (``--gif``: and its
animation).

``--reliability`` runs :func:`formation_planner.reliability.run_sweep` instead (shipped scenarios x
planners x seeds, quiet and with one core busy, random crossing scenarios and random scenarios with
moving obstacles (``--moving N``); each run its own
process), prints one line per run and a summary, writes the JSON, copies failed runs' reports to
``FILE_failures/``, and exits 1 when any run failed. Subsets: ``--only``, ``--seeds``, ``--random N``,
``--no-busy``, ``--planners``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from ..bench import ABLATION, SEED_FIG14_S, grid_scenario, run_case, run_orca_case
from ..compare import METHODS, compare_cases, side_by_side_markdown
from ..exceptions import FormationError
from ..outputs import prepare_output_dir
from ..scenario import Scenario, deterministic_scenario
from ..settings import PlannerKind

ORCA = "orca"


def _names(values: list[str] | None) -> list[str]:
    """``--x a,b c`` -> ``[a, b, c]``."""
    return [v for item in values or [] for v in item.split(",") if v]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="formation-bench", description=__doc__.splitlines()[0])
    p.add_argument("--planner", choices=[*(k.value for k in PlannerKind), ORCA], default="milp")
    p.add_argument("--robots", type=int, default=None, help="only this number of robots (1..8)")
    p.add_argument("--obstacles", type=int, default=None, help="only this number of obstacles (0..6)")
    p.add_argument("--json", required=True, help="output JSON file")
    p.add_argument("--no-scale", action="store_true", help="skip the 8 robots x 6 obstacles row")
    p.add_argument("--ablation", action="store_true", help="also run the 4 x 3 case for each MILP speed-up")
    p.add_argument(
        "--only", nargs="*", default=None, help="CCILQ/ORCA benchmark and --reliability: only these scenarios"
    )
    p.add_argument(
        "--compare",
        nargs="+",
        default=None,
        help=f"methods run beside --planner on every scenario (default: {','.join(METHODS)})",
    )
    p.add_argument("--no-compare", action="store_true", help="run the named planner alone")
    p.add_argument("--no-milp", action="store_true", help="do not run the MILP planner beside another one")
    p.add_argument("--reports", default=None, help="also write each run's report.json and PNG here")
    p.add_argument("--gif", action="store_true", help="with --reports: also each run's animation")
    p.add_argument(
        "--deterministic",
        action="store_true",
        help="work limits instead of wall-clock limits (passed on to the planners / formation-sim)",
    )
    p.add_argument("--quiet", action="store_true", help="no per-case lines")
    r = p.add_argument_group("reliability sweep (--reliability)")
    r.add_argument("--reliability", action="store_true", help="run the reliability sweep instead")
    r.add_argument("--planners", nargs="+", default=None, help="planners of the sweep (default: milp,ccilq)")
    r.add_argument("--seeds", nargs="+", type=int, default=None, help="noise seeds (default: 1 2 3 4 5)")
    r.add_argument("--random", type=int, default=None, help="random crossing scenarios (default: 100)")
    r.add_argument("--random-seed", type=int, default=1, help="seed of the crossing generator")
    r.add_argument("--moving", type=int, default=None, help="random moving-obstacle scenarios (default: 20)")
    r.add_argument("--moving-seed", type=int, default=1, help="seed of the moving-obstacle generator")
    r.add_argument("--no-busy", action="store_true", help="skip the group with one core kept busy")
    r.add_argument("--pose-noise", type=float, default=None, help="m (default: 0.003)")
    r.add_argument("--process-noise", type=float, default=None, help="m/sqrt(s) (default: 0.005)")
    r.add_argument("--run-timeout", type=float, default=None, help="s per run (default: 900)")
    r.add_argument("--keep", default=None, help="keep every run's report.json under this directory")
    return p


def _grid_cases(args: argparse.Namespace) -> list[tuple[int, int]]:
    if args.robots is not None or args.obstacles is not None:
        robots = [args.robots] if args.robots is not None else [1, 2, 3, 4]
        obstacles = [args.obstacles] if args.obstacles is not None else [1, 2, 3]
        return [(r, o) for r in robots for o in obstacles]
    cases = [(r, o) for r in (1, 2, 3, 4) for o in (1, 2, 3)]
    if not args.no_scale:
        cases.append((8, 6))
    return cases


def _ms(v: float | None) -> str:
    return "-" if v is None else (f"{v:.1f}" if v >= 1.0 else f"{v:.3f}")


def _line(c: dict[str, Any], ccilq_columns: bool = False) -> str:
    if c.get("planner") == "ccilq":  # the seed's CCILQ convergence time (§2.4), where it gives one
        seed = c.get("seed_converge_s")
    elif str(c.get("name", "")).startswith("grid_"):  # the seed's MILP solve time (Fig. 14, its grid)
        seed = SEED_FIG14_S.get((c["robots"], c["obstacles"]))
    else:
        seed = None
    seed_s = f"{seed:.1f} s" if seed is not None else "-"
    extra = ""
    if "converge_s" in c:
        extra = f" | {c['converge_s']:.3f} s | {c.get('iterations', '-')}"
    elif ccilq_columns:  # a MILP row in the CCILQ table: no cold-convergence figures
        extra = " | - | -"
    return (
        f"| {c.get('planner', '')} | {c.get('name', '')} | {c.get('variant', 'default')} | "
        f"{c['robots']} | {c['obstacles']} | "
        f"{c['replans']} | "
        f"{_ms(c['median_ms'])} | {_ms(c['p95_ms'])} | {_ms(c['max_ms'])} | {c['total_s']:.1f} | "
        f"{'yes' if c['reached'] else 'NO'} | {c['collisions']} | {seed_s}{extra} |"
    )


def write_table(cases: list[dict[str, Any]], path: Path, planner: str) -> str:
    head = (
        "| planner | case | variant | robots | obstacles | replans | median ms | p95 ms | max ms | "
        "time to goals s | reached | collisions | seed (one solve) |"
    )
    sep = "|---" * 13 + "|"
    if planner == "ccilq":
        head += " cold converge | iterations |"
        sep += "---|---|"
        about = [
            "Replan times are wall-clock per receding-horizon replan, closed loop to the goals (the first",
            "replan is the cold solve). The seed's figure is its average CCILQ convergence time for one",
            "solve (§2.4; published for the four formations only). Rows `milp` are the same scenarios run",
            "closed loop with the MILP planner.",
        ]
    elif planner == ORCA:
        about = [
            "The ORCA baseline (`formation_planner.baseline`: RVO2 through pyrvo along shortest-path",
            "guidance, tracked by turn-rate-limited unicycles) on every shipped scenario; times are",
            "wall-clock per control step (guidance + ORCA for all robots), rows `milp`/`ccilq` the same",
            "scenarios with the planners (per replan).",
        ]
    else:
        about = [
            "Replan times are wall-clock per receding-horizon replan, closed loop to the goals. The seed's",
            "figure is one full-horizon Gurobi solve (Fig. 14; the text publishes only the value shown).",
        ]
    lines = [
        f"# formation-bench --planner {planner}",
        "",
        *about,
        "",
        head,
        sep,
        *(_line(c, planner == "ccilq") for c in cases),
    ]
    text = "\n".join(lines) + "\n"
    if len({c.get("planner") for c in cases}) > 1:
        text += "\n" + side_by_side_markdown(cases)
    path.write_text(text)
    return text


def write_heatmap(cases: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    grid = [
        c
        for c in cases
        if c.get("planner") == "milp"
        and c.get("variant", "default") == "default"
        and c["robots"] <= 4
        and 1 <= c["obstacles"] <= 3
    ]
    if not grid:
        return
    M = np.full((4, 3), np.nan)
    for c in grid:
        M[c["robots"] - 1, c["obstacles"] - 1] = c["p95_ms"]
    fig, ax = plt.subplots(figsize=(5, 4.2), dpi=110)
    im = ax.imshow(M, cmap="viridis", origin="lower")
    for i in range(4):
        for j in range(3):
            if np.isfinite(M[i, j]):
                ax.text(j, i, f"{M[i, j]:.0f}", ha="center", va="center", color="white", fontsize=10)
    ax.set_xticks(range(3), [str(j + 1) for j in range(3)])
    ax.set_yticks(range(4), [str(i + 1) for i in range(4)])
    ax.set_xlabel("obstacles")
    ax.set_ylabel("robots")
    ax.set_title("MILP replan p95 [ms], closed loop\n(seed Fig. 14: up to 98 300 ms, one solve)", fontsize=9)
    fig.colorbar(im, ax=ax, label="ms")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _methods(args: argparse.Namespace) -> list[str]:
    """The named planner first, then the others of ``--compare``."""
    if args.no_compare:
        return [args.planner]
    comp = _names(args.compare) if args.compare is not None else list(METHODS)
    bad = [m for m in comp if m not in METHODS]
    if bad:
        raise FormationError(f"--compare: unknown method {bad}; choose from {list(METHODS)}")
    out = [args.planner] + [m for m in comp if m != args.planner]
    return [m for m in out if not (args.no_milp and m == "milp" and args.planner != "milp")]


def _run_methods(
    name: str, scen: Scenario, methods: list[str], args: argparse.Namespace, cases: list[dict[str, Any]]
) -> None:
    """Every method of ``methods`` on one scenario, appended to ``cases`` (and printed)."""
    for m in methods:
        if m == ORCA:
            c = run_orca_case(scen, out_dir=args.reports, gif=args.gif)
        elif m == "ccilq" and args.planner == "ccilq":  # the CCILQ benchmark: with cold convergence figures
            from ..bench_ccilq import run_ccilq_case

            c = run_ccilq_case(name, scen, out_dir=args.reports, gif=args.gif)
        else:
            c = run_case(scen, PlannerKind(m), out_dir=args.reports, gif=args.gif)
        c["name"] = name
        cases.append(c)
        if not args.quiet:
            print(_line(c, args.planner == "ccilq"), flush=True)


def _reliability(args: argparse.Namespace, out: Path) -> int:
    from ..bench_ccilq import SCENARIO_DIR
    from ..reliability import SweepSettings, run_sweep, summary_lines

    base = SweepSettings()
    settings = SweepSettings(
        planners=tuple(_names(args.planners)) if args.planners else base.planners,
        seeds=tuple(args.seeds) if args.seeds else base.seeds,
        only=tuple(_names(args.only)) if args.only else None,
        random=args.random if args.random is not None else base.random,
        random_seed=args.random_seed,
        moving=args.moving if args.moving is not None else base.moving,
        moving_seed=args.moving_seed,
        busy=not args.no_busy,
        pose_noise=args.pose_noise if args.pose_noise is not None else base.pose_noise,
        process_noise=args.process_noise if args.process_noise is not None else base.process_noise,
        deterministic=args.deterministic,
        run_timeout_s=args.run_timeout if args.run_timeout is not None else base.run_timeout_s,
    )
    settings.validate()
    result = run_sweep(
        settings,
        SCENARIO_DIR,
        keep=Path(args.keep) if args.keep else None,
        failures_dir=out.with_name(out.stem + "_failures"),
        echo=(lambda _s: None) if args.quiet else (lambda s: print(s, flush=True)),
    )
    data = result.to_dict()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(data, indent=1))
    print("\n".join(summary_lines(data["summary"])))
    fails = data["failures"]
    print(f"{len(data['runs']) - len(fails)}/{len(data['runs'])} runs reached without collision; wrote {out}")
    return 1 if fails else 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    out = Path(args.json)
    cases: list[dict[str, Any]] = []
    try:
        prepare_output_dir(out.parent)  # before the benchmark, not after it
        if args.reliability:
            return _reliability(args, out)
        methods = _methods(args)
        if args.planner in ("ccilq", ORCA):
            from ..bench_ccilq import ccilq_cases, shipped_scenarios

            scenarios = ccilq_cases() if args.planner == "ccilq" else shipped_scenarios()
            only = _names(args.only)
            unknown = sorted(set(only) - {n for n, _ in scenarios})
            if unknown:
                raise FormationError(
                    f"--only: unknown scenario {unknown}; known: {[n for n, _ in scenarios]}"
                )
            for name, scen in scenarios:
                if args.robots is not None and len(scen.robots) != args.robots:
                    continue
                if only and name not in only:
                    continue
                _run_methods(
                    name, deterministic_scenario(scen) if args.deterministic else scen, methods, args, cases
                )
        else:
            for r, o in _grid_cases(args):
                scen = grid_scenario(r, o)
                _run_methods(
                    scen.name,
                    deterministic_scenario(scen) if args.deterministic else scen,
                    methods,
                    args,
                    cases,
                )
            if args.ablation:
                for label, over in ABLATION:
                    c = run_case(grid_scenario(4, 3), PlannerKind.MILP, variant=label, overrides=over)
                    cases.append(c)
                    if not args.quiet:
                        print(_line(c), flush=True)
    except FormationError as ex:
        print(f"formation-bench: error: {ex}", file=sys.stderr)
        return 2
    try:
        out.write_text(json.dumps({"cases": cases, "comparison": compare_cases(cases)}, indent=1))
        text = write_table(cases, out.with_suffix(".md"), args.planner)
        if args.planner == "milp":
            write_heatmap(cases, out.with_suffix(".png"))
    except OSError as ex:
        print(f"formation-bench: error: cannot write {out}: {ex.strerror or ex}", file=sys.stderr)
        return 2
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
