"""Side-by-side view of the planners and the ORCA baseline from one benchmark run.

Every figure comes from the cases' ``figures`` (recomputed from raw trajectories by
:mod:`formation_planner.metrics`); this module only lines them up and judges each planner against
the baseline on the issue's targets: arrival no later than the baseline's + 5 %, and a lower mean
formation error on every formation scenario (two robots or more).

Entry points
------------
:func:`arrival_verdict`, :func:`formation_verdict`
    A planner's figure against the baseline's: ``(verdict, text)`` with verdict ``"lead"``, ``"par"``
    (arrival within the 5 % allowance; formation errors within 1 mm) or ``"behind"`` (None when there
    is nothing to compare).
:func:`compare_cases`
    Per planner: how many scenarios it reached, arrived within the allowance, kept formation better.
:func:`side_by_side_markdown`
    The Markdown table (one row per scenario and method) with those verdicts and the summary.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

#: The baseline's name in the cases.
BASELINE = "orca"
#: Method order in the table.
METHODS = ("milp", "ccilq", BASELINE)
#: A planner's arrival counts as on par with the baseline's up to this fraction later.
ARRIVAL_SLACK = 0.05
#: Two mean formation errors closer than this are a tie, m.
FORMATION_TIE_M = 0.001


def arrival_verdict(
    ours: float | None, base: float | None, slack: float = ARRIVAL_SLACK
) -> tuple[str | None, str]:
    """Judge an arrival time (s; None: not reached) against the baseline's.

    ``lead`` when earlier, ``par`` when at most ``slack`` later, ``behind`` when later than that or not
    reached while the baseline reached; ``lead`` when the baseline did not reach and we did.
    """
    if ours is None and base is None:
        return None, "neither reached"
    if ours is None:
        return "behind", "**behind**: not reached"
    if base is None:
        return "lead", "**lead**: ORCA did not reach"
    rel = ours / base - 1.0
    if ours < base:
        return "lead", f"**lead** {rel * 100:+.1f} %"
    if ours <= base * (1.0 + slack):
        return "par", f"par {rel * 100:+.1f} %"
    return "behind", f"**behind** {rel * 100:+.1f} %"


def formation_verdict(
    ours: float | None, base: float | None, tie: float = FORMATION_TIE_M
) -> tuple[str | None, str]:
    """Judge a mean formation error (m) against the baseline's: ``lead`` when lower by more than
    ``tie``, ``par`` within it (both keep the formation to the millimetre), ``behind`` otherwise."""
    if ours is None or base is None:
        return None, "-"
    d = ours - base
    if abs(d) <= tie:
        return "par", f"par {d * 1000:+.1f} mm"
    rel = f"{(ours / base - 1.0) * 100:+.0f} %" if base > 0 else f"{d * 1000:+.0f} mm"
    if d < 0:
        return "lead", f"**lead** {rel}"
    return "behind", f"**behind** {rel}"


def _by_scenario(cases: Sequence[dict[str, Any]]) -> dict[str, dict[str, dict[str, Any]]]:
    """``{name: {planner: figures}}`` of the default-variant cases, in first-seen order."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for c in cases:
        if c.get("variant", "default") != "default" or "figures" not in c:
            continue
        out.setdefault(str(c["name"]), {})[str(c["planner"])] = dict(c["figures"], robots=c.get("robots"))
    return out


def compare_cases(cases: Sequence[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per planner (every method but the baseline): counts against the baseline over the scenarios
    that both ran.

    Returns
    -------
    dict
        ``{planner: {"scenarios", "reached", "baseline_reached", "collided", "baseline_collided",
        "arrival_lead", "arrival_par", "arrival_behind", "arrival_ok_fraction", "formation_scenarios",
        "formation_lead", "formation_par", "formation_behind", "median_compute_ms",
        "baseline_median_compute_ms"}}``.
        ``arrival_ok_fraction`` is lead + par over the scenarios the baseline reached.
    """
    table = _by_scenario(cases)
    planners = [m for m in METHODS if m != BASELINE and any(m in v for v in table.values())]
    planners += sorted({p for v in table.values() for p in v} - set(METHODS))
    out: dict[str, dict[str, Any]] = {}
    for p in planners:
        rows = [(v[p], v[BASELINE]) for v in table.values() if p in v and BASELINE in v]
        s: dict[str, Any] = {
            "scenarios": len(rows),
            "reached": sum(bool(a["reached"]) for a, _ in rows),
            "baseline_reached": sum(bool(b["reached"]) for _, b in rows),
            "collided": sum(bool(a["collided"]) for a, _ in rows),
            "baseline_collided": sum(bool(b["collided"]) for _, b in rows),
        }
        arr = [arrival_verdict(a["arrival_s"], b["arrival_s"])[0] for a, b in rows if b["reached"]]
        s["arrival_lead"] = arr.count("lead")
        s["arrival_par"] = arr.count("par")
        s["arrival_behind"] = arr.count("behind")
        s["arrival_ok_fraction"] = (arr.count("lead") + arr.count("par")) / len(arr) if arr else None
        form = [
            formation_verdict(a["formation_error_m"], b["formation_error_m"])[0]
            for a, b in rows
            if a.get("formation_error_m") is not None and b.get("formation_error_m") is not None
        ]
        s["formation_scenarios"] = len(form)
        s["formation_lead"] = form.count("lead")
        s["formation_par"] = form.count("par")
        s["formation_behind"] = form.count("behind")
        meds = sorted(a["compute_ms"]["median"] for a, _ in rows if a["compute_ms"]["median"] is not None)
        bmeds = sorted(b["compute_ms"]["median"] for _, b in rows if b["compute_ms"]["median"] is not None)
        s["median_compute_ms"] = meds[len(meds) // 2] if meds else None
        s["baseline_median_compute_ms"] = bmeds[len(bmeds) // 2] if bmeds else None
        out[p] = s
    return out


def _mm(v: float | None) -> str:
    return "-" if v is None else f"{v * 1000:.1f}"


def _cell_clear(f: dict[str, Any]) -> str:
    c = _mm(f.get("min_obstacle_clearance_m"))
    if f["collision"]["obstacle_segments"]:
        c += " **COLLISION**"
    return c


def _cell_pair(f: dict[str, Any]) -> str:
    c = _mm(f.get("min_robot_distance_m"))
    if f["collision"]["pair_segments"]:
        c += " **COLLISION**"
    return c


def _cell_ms(f: dict[str, Any]) -> str:
    ms = f["compute_ms"]
    if ms["median"] is None:
        return "-"
    return f"{ms['median']:.2f} / {ms['p95']:.2f} / {ms['max']:.2f}"


def side_by_side_markdown(cases: Sequence[dict[str, Any]]) -> str:
    """The side-by-side Markdown section: one row per scenario and method, verdicts against ORCA,
    then one summary line per planner."""
    table = _by_scenario(cases)
    lines = [
        "## Side by side: MILP, CCILQ and the ORCA baseline (same run, same simulated world)",
        "",
        "Figures recomputed from the raw trajectories (`formation_planner.metrics`). Arrival: first time",
        "every robot is within the goal tolerance. Clearance: smallest body-to-obstacle distance; pair:",
        "smallest centre distance (the limit is `d_min`); **COLLISION** marks a body more than 5 mm inside",
        "an obstacle or a pair more than 10 mm inside `d_min`. Formation error: mean distance of the",
        "followers from leader + offset over the run. Compute: wall-clock per control step (replan),",
        "median / p95 / max. Verdicts against ORCA: **lead** (earlier / lower), **behind**, or par",
        f"(arrival at most {ARRIVAL_SLACK * 100:.0f} % later, the issue's allowance; formation errors within "
        f"{FORMATION_TIE_M * 1000:.0f} mm).",
        "",
        "| scenario | method | reached | arrival s | vs ORCA | min clearance mm | min pair mm | "
        "formation error m | vs ORCA | compute ms/step |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, methods in table.items():
        base = methods.get(BASELINE)
        order = [m for m in METHODS if m in methods] + sorted(set(methods) - set(METHODS))
        for k, m in enumerate(order):
            f = methods[m]
            arr = "-" if f["arrival_s"] is None else f"{f['arrival_s']:.1f}"
            ferr = "-" if f.get("formation_error_m") is None else f"{f['formation_error_m']:.3f}"
            if m == BASELINE or base is None:
                va, vf = ("baseline", "baseline") if m == BASELINE else ("-", "-")
            else:
                va = arrival_verdict(f["arrival_s"], base["arrival_s"])[1]
                vf = formation_verdict(f.get("formation_error_m"), base.get("formation_error_m"))[1]
            lines.append(
                f"| {name if k == 0 else ''} | {m} | {'yes' if f['reached'] else '**NO**'} | {arr} | {va} | "
                f"{_cell_clear(f)} | {_cell_pair(f)} | {ferr} | {vf} | {_cell_ms(f)} |"
            )
    summary = compare_cases(cases)
    if summary:
        lines += [
            "",
            "Against the baseline (targets: arrival within +5 % on >= 90 % of the scenarios, lower "
            "formation error on every formation scenario):",
            "",
        ]
        for p, s in summary.items():
            frac = s["arrival_ok_fraction"]
            fr = "n/a" if frac is None else f"{frac * 100:.0f} %"
            ms = s["median_compute_ms"]
            bms = s["baseline_median_compute_ms"]
            cost = (
                f"; compute per step (median of medians) {ms:.2f} ms against ORCA's {bms:.3f} ms"
                if ms is not None and bms is not None
                else ""
            )
            lines.append(
                f"- **{p}**: reached {s['reached']}/{s['scenarios']} (ORCA {s['baseline_reached']}/"
                f"{s['scenarios']}), collided {s['collided']} (ORCA {s['baseline_collided']}); arrival lead "
                f"{s['arrival_lead']}, par {s['arrival_par']}, behind {s['arrival_behind']} "
                f"(within +5 %: {fr}); formation error lower on {s['formation_lead']} of "
                f"{s['formation_scenarios']} formation scenarios (tie within 1 mm on {s['formation_par']}, "
                f"higher on {s['formation_behind']}){cost}."
            )
    return "\n".join(lines) + "\n"
