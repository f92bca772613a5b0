"""The planner node's ``/diagnostics`` report, decided without ROS (pure).

:func:`planner_report` rates the planner from its status and its recent replans:

=========  ==========================================================================================
level      when
=========  ==========================================================================================
ERROR      the planner raised (state ``error``)
WARN       e-stop engaged; a robot is uncontrolled or stale (the others hold); more than
           ``fallback_warn_fraction`` of the recent replans fell back; the 95th percentile of the
           solve times exceeds the replan period
STALE      some robot has never sent a pose (``waiting_for_poses``)
OK         otherwise (waiting for a goal, planning, goal reached)
=========  ==========================================================================================

``hardware_id`` is ``formation``; ``name`` the node's fully qualified name.
"""

from __future__ import annotations

from collections.abc import Sequence

from formation_msgs_py.diagnostics import DiagnosticReport, Level, worst
from formation_msgs_py.status import PlannerState, PlannerStatus

HARDWARE_ID = "formation"


def percentile(values: Sequence[float], q: float) -> float | None:
    """The ``q``-th percentile (0..100) of ``values`` by linear interpolation (None for no values)."""
    if not values:
        return None
    s = sorted(float(v) for v in values)
    pos = (len(s) - 1) * min(max(q, 0.0), 100.0) / 100.0
    lo = int(pos)
    hi = min(lo + 1, len(s) - 1)
    return s[lo] + (s[hi] - s[lo]) * (pos - lo)


def planner_report(
    name: str,
    status: PlannerStatus,
    solve_ms: Sequence[float],
    fallbacks: int,
    replans: int,
    replan_period_s: float,
    fallback_warn_fraction: float,
) -> DiagnosticReport:
    """The planner's report.

    Parameters
    ----------
    status : PlannerStatus
        The status of the last tick.
    solve_ms : sequence of float
        Solve times of the recent replans, ms.
    fallbacks, replans : int
        Of the recent replans (the same window), how many fell back (or found no safe motion).
    replan_period_s : float
        ``1 / replan_rate_hz``, s.
    fallback_warn_fraction : float
        Above this fraction of fallbacks: WARN.
    """
    rate = fallbacks / replans if replans else None
    p50, p95, p99 = (percentile(solve_ms, q) for q in (50, 95, 99))
    levels: list[Level] = []
    problems: list[str] = []

    def flag(level: Level, text: str) -> None:
        levels.append(level)
        problems.append(text)

    st = status.state
    if st is PlannerState.ERROR:
        flag(Level.ERROR, status.reason)
    if st is PlannerState.WAITING_FOR_POSES:
        flag(Level.STALE, f"no pose yet from {list(status.waiting_for)}")
    if status.estop:
        flag(Level.WARN, "e-stop engaged: every robot holds")
    if status.uncontrolled:
        flag(Level.WARN, f"not following their plans: {sorted(status.uncontrolled)}")
    if status.stale:
        flag(Level.WARN, f"stale poses: {list(status.stale)}")
    if rate is not None and rate > fallback_warn_fraction:
        flag(Level.WARN, f"{rate:.0%} of the last {replans} replans fell back")
    if p95 is not None and p95 > 1e3 * replan_period_s:
        flag(Level.WARN, f"solve p95 {p95:.0f} ms exceeds the replan period {1e3 * replan_period_s:.0f} ms")
    level = worst(levels)
    message = "; ".join(problems) if problems else st.value.replace("_", " ")
    goal = status.goal or {}
    values = {
        "state": st.value,
        "planner": status.planner,
        "solve_ms_p50": p50,
        "solve_ms_p95": p95,
        "solve_ms_p99": p99,
        "solve_ms_max": max(solve_ms) if solve_ms else None,
        "replans": replans,
        "fallback_rate": rate,
        "stale": list(status.stale),
        "uncontrolled": sorted(status.uncontrolled),
        "estop": status.estop,
        "goal_id": goal.get("id"),
        "goal_source": goal.get("source"),
    }
    return DiagnosticReport(name, HARDWARE_ID, level, message[:400], values)
