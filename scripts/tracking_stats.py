"""Tracking-error statistics of recorded runs: what the planner's "uncontrolled" thresholds derive from.

Replays the poses and plans of one or more recordings (``run.mcap`` of ``formation-demo`` or of
``formation-record`` in a lab) through :class:`formation_planner.ros.tracking.TrackingMonitor`, with the
planner's evaluation every 0.1 s (log time) and its fresh start (``grace_s``) at every new goal, and
prints the percentiles of the position and velocity
errors of every robot, and how many evaluations the given settings would flag. In healthy runs (every
robot following its plans) the 99th percentiles are what ``uncontrolled.position_error_p99_m`` and
``uncontrolled.velocity_error_p99_mps`` should be set to; the threshold is ``threshold_multiple`` times
them.

Usage::

    python scripts/tracking_stats.py out/demo/run.mcap [more.mcap ...] [--lookback 0.5] [--window 0.4]
    python scripts/tracking_stats.py runs/*.mcap --json stats.json

Also prints the robots that the recorded planner itself reported as uncontrolled (``/formation/status``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np

from formation_msgs_py import names
from formation_msgs_py.convert import ConversionError, path_to_arrays, pose_from_msg
from formation_planner.ros.bag import read_messages, topic_counts
from formation_planner.ros.tracking import TrackingMonitor, UncontrolledSettings

TICK_S = 0.1


def robots_of(bag: Path) -> list[str]:
    counts = topic_counts(bag)
    poses = {t.split("/")[1] for (t, _), n in counts.items() if t.endswith("/" + names.POSE) and n}
    plans = {t.split("/")[1] for (t, _), n in counts.items() if t.endswith("/" + names.PLAN) and n}
    return sorted(poses & plans)


def replay(
    bag: Path, settings: UncontrolledSettings
) -> tuple[list[float], list[float], int, set[str], set[str]]:
    """Position and velocity errors of every evaluation, the evaluations beyond a threshold, the robots
    these settings mark uncontrolled (beyond for ``persist_s``), the robots the recorded planner
    reported uncontrolled."""
    ids = robots_of(bag)
    mon = TrackingMonitor(ids, settings)
    pose_topics = {names.pose_topic(i): i for i in ids}
    plan_topics = {names.plan_topic(i): i for i in ids}
    pos: list[float] = []
    vel: list[float] = []
    flagged = 0
    reported: set[str] = set()
    marked: set[str] = set()
    next_tick = None
    goal_seen = None
    wanted = [*pose_topics, *plan_topics, names.STATUS_TOPIC]
    for topic, _, log_ns, msg in read_messages(bag, wanted):
        t_log = log_ns * 1e-9
        if topic in pose_topics:
            try:
                x, y, _, stamp = pose_from_msg(msg)
            except ConversionError:
                continue
            mon.on_pose(pose_topics[topic], stamp, x, y)
        elif topic in plan_topics:
            try:
                times, states, _ = path_to_arrays(msg)
            except ConversionError:
                continue
            mon.on_plan(plan_topics[topic], times, states[:, :2], t_log)
        else:
            try:
                st = json.loads(msg.data)
            except ValueError:
                continue
            reported |= set(st.get("uncontrolled") or {})
            goal = (st.get("goal") or {}).get("accepted_at")
            if goal != goal_seen:  # a new goal: the planner's monitor starts over (grace_s)
                goal_seen = goal
                mon.reset(t_log)
            continue
        if next_tick is None:
            next_tick = t_log
        while t_log >= next_tick:
            for rid, tr in mon.evaluate(next_tick).items():
                if tr.uncontrolled:
                    marked.add(rid)
                pos.append(tr.position_error_m)
                vel.append(tr.velocity_error_mps)
                flagged += int(
                    tr.position_error_m > settings.position_threshold_m
                    or tr.velocity_error_mps > settings.velocity_threshold_mps
                )
            next_tick += TICK_S
    return pos, vel, flagged, marked, reported


def figures(values: list[float]) -> dict[str, float | int | None]:
    if not values:
        return {"n": 0, "p50": None, "p95": None, "p99": None, "max": None}
    a = np.asarray(values)
    return {
        "n": len(values),
        "p50": round(float(np.percentile(a, 50)), 4),
        "p95": round(float(np.percentile(a, 95)), 4),
        "p99": round(float(np.percentile(a, 99)), 4),
        "max": round(float(a.max()), 4),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("bags", nargs="+", help="recordings (run.mcap)")
    p.add_argument("--lookback", type=float, default=UncontrolledSettings.lookback_s, help="lookback_s, s")
    p.add_argument("--window", type=float, default=UncontrolledSettings.window_s, help="window_s, s")
    p.add_argument("--json", help="write the figures to this file")
    args = p.parse_args(argv)
    settings = dataclasses.replace(UncontrolledSettings(), lookback_s=args.lookback, window_s=args.window)
    all_pos: list[float] = []
    all_vel: list[float] = []
    out: dict[str, object] = {"settings": dataclasses.asdict(settings), "runs": {}}
    for b in args.bags:
        bag = Path(b)
        pos, vel, flagged, marked, reported = replay(bag, settings)
        all_pos += pos
        all_vel += vel
        run = {"position_error_m": figures(pos), "velocity_error_mps": figures(vel), "beyond": flagged,
               "marked_uncontrolled": sorted(marked), "reported_uncontrolled": sorted(reported)}  # fmt: skip
        out["runs"][str(bag)] = run  # type: ignore[index]
        print(f"{bag}: position {run['position_error_m']}  velocity {run['velocity_error_mps']}  "
              f"beyond a threshold {flagged} times, marked uncontrolled {sorted(marked) or 'none'} "
              f"(the recorded planner: {sorted(reported) or 'none'})")  # fmt: skip
    tot = {"position_error_m": figures(all_pos), "velocity_error_mps": figures(all_vel)}
    out["all"] = tot
    print(f"all: position {tot['position_error_m']}\n     velocity {tot['velocity_error_mps']}")
    pp, vp = tot["position_error_m"]["p99"], tot["velocity_error_mps"]["p99"]
    if pp is not None and vp is not None and math.isfinite(pp) and math.isfinite(vp):
        m = settings.threshold_multiple
        print(f"thresholds at {m:g} x p99: position {m * pp:.3f} m, velocity {m * vp:.3f} m/s")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
