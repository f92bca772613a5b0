"""``formation-bench --planner milp|ccilq [--robots N] [--obstacles M] --json FILE``: closed-loop benchmark.

Without ``--robots``/``--obstacles`` the MILP benchmark runs the seed's Fig. 14 grid (robots 1–4 x
obstacles 1–3) plus the scale row (8 robots, 6 obstacles); ``--ablation`` adds the 4 x 3 case under each
speed-up of the MILP planner in turn. The CCILQ benchmark runs the seed's four formations and
obstacle scenarios (see :mod:`formation_planner.bench_ccilq`), each also with the MILP planner
(``planner: "milp"`` cases) unless ``--no-milp``. Writes the JSON cases, a heat map PNG
and a Markdown table beside the seed's published figures (same stem as the JSON file).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from ..bench import ABLATION, SEED_FIG14_S, grid_scenario, run_case
from ..exceptions import FormationError
from ..settings import PlannerKind


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="formation-bench", description=__doc__.splitlines()[0])
    p.add_argument("--planner", choices=[k.value for k in PlannerKind], default="milp")
    p.add_argument("--robots", type=int, default=None, help="only this number of robots (1..8)")
    p.add_argument("--obstacles", type=int, default=None, help="only this number of obstacles (0..6)")
    p.add_argument("--json", required=True, help="output JSON file")
    p.add_argument("--no-scale", action="store_true", help="skip the 8 robots x 6 obstacles row")
    p.add_argument("--ablation", action="store_true", help="also run the 4 x 3 case for each MILP speed-up")
    p.add_argument("--only", nargs="*", default=None, help="CCILQ benchmark: only these case names")
    p.add_argument(
        "--no-milp", action="store_true", help="CCILQ benchmark: skip the same runs with the MILP planner"
    )
    p.add_argument("--quiet", action="store_true", help="no per-case lines")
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
        f"{c['median_ms']:.1f} | {c['p95_ms']:.1f} | {c['max_ms']:.1f} | {c['total_s']:.1f} | "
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
        if c.get("variant", "default") == "default" and c["robots"] <= 4 and 1 <= c["obstacles"] <= 3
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


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    out = Path(args.json)
    cases: list[dict[str, Any]] = []
    try:
        if args.planner == "ccilq":
            from ..bench_ccilq import ccilq_cases, run_ccilq_case

            for name, scen in ccilq_cases():
                if args.robots is not None and len(scen.robots) != args.robots:
                    continue
                if args.only and name not in args.only:
                    continue
                c = run_ccilq_case(name, scen)
                cases.append(c)
                if not args.quiet:
                    print(_line(c, True), flush=True)
                if not args.no_milp:  # the same run timed with the MILP planner, side by side
                    m = run_case(scen, PlannerKind.MILP)
                    m["name"] = name
                    cases.append(m)
                    if not args.quiet:
                        print(_line(m, True), flush=True)
        else:
            for r, o in _grid_cases(args):
                c = run_case(grid_scenario(r, o), PlannerKind.MILP)
                cases.append(c)
                if not args.quiet:
                    print(_line(c), flush=True)
            if args.ablation:
                for label, over in ABLATION:
                    c = run_case(grid_scenario(4, 3), PlannerKind.MILP, variant=label, overrides=over)
                    cases.append(c)
                    if not args.quiet:
                        print(_line(c), flush=True)
    except FormationError as ex:
        print(f"formation-bench: {ex}", file=sys.stderr)
        return 2
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"cases": cases}, indent=1))
    text = write_table(cases, out.with_suffix(".md"), args.planner)
    if args.planner == "milp":
        write_heatmap(cases, out.with_suffix(".png"))
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
