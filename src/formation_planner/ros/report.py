"""A recorded run (rosbag2 MCAP) turned into the foundation's ``report.json`` and figures (no rclpy).

:func:`load_run` reads the poses (``/<id>/pose``: trajectories from what the tracker or simulator
published, stamped at capture), the plans (``/<id>/plan``) and the planner status
(``/formation/status``: replans, solve times, the goal in force). :func:`run_result` resamples the
trajectories on a common time grid (linear interpolation, headings unwrapped) from the moment the
goal was accepted to the last moment every robot has a pose, and builds a
:class:`formation_planner.sim.SimResult`, so that :func:`formation_planner.sim.report_dict` and
:func:`formation_planner.outputs.run_view` give the same report and figures as ``formation-sim``.

Obstacles: the scenario file's static ones, plus what ``/formation/obstacles`` said during the run
(:func:`obstacle_tracks`: the simulator's moving obstacles, the tracker's people, ``formation-obstacle``),
each as the straight motion its messages describe, so the run is judged against where every
obstacle was at each instant.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from formation_msgs_py import names
from formation_msgs_py.convert import (
    ConversionError,
    obstacles_from_msg,
    path_to_arrays,
    pose_from_msg,
    stamp_to_ns,
)
from formation_msgs_py.obstacles import ObstacleAction, ObstacleUpdate

from ..geometry import ConvexPolygon
from ..plan import Plan, PlanStatus
from ..safety import trajectory_figures
from ..scenario import Scenario
from ..settings import PlannerKind
from ..sim import ReplanRecord, SimResult
from ..world import ObstacleMotion
from .bag import read_messages

FloatArray = NDArray[np.float64]


@dataclass(eq=False)
class RecordedRun:
    """What a recording holds for the robots ``ids`` (times in ROS time, s)."""

    ids: tuple[str, ...]
    pose_times: dict[str, FloatArray]
    pose_states: dict[str, FloatArray]
    plans: dict[int, dict[str, FloatArray]] = field(default_factory=dict)  # t0 (ns) -> id -> states
    statuses: list[dict[str, Any]] = field(default_factory=list)
    goal_log_times: list[float] = field(default_factory=list)
    #: ``/formation/obstacles`` messages: (arrival time s, checked updates), in arrival order
    obstacle_msgs: list[tuple[float, list[ObstacleUpdate]]] = field(default_factory=list)

    @property
    def last_status(self) -> dict[str, Any] | None:
        return self.statuses[-1] if self.statuses else None

    def goal_accepted_at(self) -> float | None:
        """ROS time the first goal was accepted (status), else when a goal message was logged."""
        for s in self.statuses:
            g = s.get("goal")
            if g and g.get("accepted_at"):
                return float(g["accepted_at"])
        return self.goal_log_times[0] if self.goal_log_times else None


def load_run(path: str | Path, ids: Sequence[str]) -> RecordedRun:
    """Read poses, plans, statuses and goal messages of robots ``ids`` from a recording."""
    ids = tuple(ids)
    topics = {names.pose_topic(i): i for i in ids}
    plan_topics = {names.plan_topic(i): i for i in ids}
    wanted = [*topics, *plan_topics, names.STATUS_TOPIC, names.GOAL_TOPIC, names.OBSTACLES_TOPIC]
    t: dict[str, list[float]] = {i: [] for i in ids}
    x: dict[str, list[tuple[float, float, float]]] = {i: [] for i in ids}
    run = RecordedRun(ids, {}, {})
    for topic, _, log_ns, msg in read_messages(path, wanted):
        if topic in topics:
            try:
                px, py, th, stamp = pose_from_msg(msg)
            except ConversionError:
                continue
            rid = topics[topic]
            t[rid].append(stamp)
            x[rid].append((px, py, th))
        elif topic in plan_topics:
            try:
                _, states, _ = path_to_arrays(msg)
            except ConversionError:
                continue
            run.plans.setdefault(stamp_to_ns(msg.header.stamp), {})[plan_topics[topic]] = states
        elif topic == names.STATUS_TOPIC:
            try:
                run.statuses.append(json.loads(msg.data))
            except ValueError:
                continue
        elif topic == names.GOAL_TOPIC:
            run.goal_log_times.append(log_ns * 1e-9)
        elif topic == names.OBSTACLES_TOPIC:
            ups, _ = obstacles_from_msg(msg)
            run.obstacle_msgs.append((log_ns * 1e-9, ups))
    for i in ids:
        order = np.argsort(np.array(t[i]), kind="stable")
        run.pose_times[i] = np.array(t[i], dtype=float)[order]
        st = np.array(x[i], dtype=float).reshape(-1, 3)[order]
        if len(st):
            st[:, 2] = np.unwrap(st[:, 2])
        run.pose_states[i] = st
    return run


@dataclass(frozen=True, eq=False)
class ObstacleSpan:
    """One stretch of a live obstacle's recorded motion: ``polygon`` at ``stamp`` (s), moving at
    ``velocity`` (m/s), from ``start`` to ``end`` (s, ROS time)."""

    name: str
    polygon: ConvexPolygon
    velocity: tuple[float, float]
    stamp: float
    start: float
    end: float


def obstacle_tracks(msgs: Sequence[tuple[float, list[ObstacleUpdate]]], end: float) -> list[ObstacleSpan]:
    """The recorded live obstacles as straight-motion spans: consecutive ADDs of a name that agree
    (the next is where the previous predicts it, same velocity) extend one span; a change starts a
    new one; a DELETE, a DELETEALL or the lifetime running out ends it (``end``: the run's end)."""
    open_: dict[str, tuple[ObstacleSpan, float]] = {}  # name -> (span, expiry)
    out: list[ObstacleSpan] = []

    def close(name: str, t: float) -> None:
        span, expires = open_.pop(name)
        out.append(
            ObstacleSpan(span.name, span.polygon, span.velocity, span.stamp, span.start, min(t, expires))
        )

    for arrival, ups in msgs:
        for u in ups:
            if u.action is ObstacleAction.DELETEALL:
                for k in [k for k in open_ if not u.ns or k.rsplit("/", 1)[0] == u.ns]:
                    close(k, arrival)
                continue
            if u.action is ObstacleAction.DELETE:
                if u.name in open_:
                    close(u.name, arrival)
                continue
            stamp = u.stamp_ns * 1e-9 if u.stamp_ns > 0 else arrival
            poly = ConvexPolygon.from_vertices(np.asarray(u.vertices, dtype=float))
            expires = stamp + u.lifetime_s if u.lifetime_s > 0 else math.inf
            cur = open_.get(u.name)
            if cur is not None and cur[1] < stamp:
                close(u.name, cur[1])  # expired before this update
                cur = None
            if cur is not None:
                span = cur[0]
                pred = span.polygon.translated((stamp - span.stamp) * np.asarray(span.velocity))
                same = (
                    span.velocity == u.velocity
                    and len(pred.vertices) == len(poly.vertices)
                    and float(np.max(np.abs(pred.vertices - poly.vertices))) <= 1e-4
                )
                if same:
                    open_[u.name] = (span, expires)
                    continue
                close(u.name, stamp)
            open_[u.name] = (ObstacleSpan(u.name, poly, u.velocity, stamp, stamp, math.inf), expires)
    for k in list(open_):
        close(k, end)
    return out


def with_recorded_obstacles(scen: Scenario, spans: Sequence[ObstacleSpan], t0: float) -> Scenario:
    """``scen`` with its static obstacles and the recorded spans, on the clock of a run starting at
    ``t0`` (s, ROS time): what :func:`formation_planner.sim.report_dict` and the figures need."""
    import dataclasses

    static = scen.static_world()
    polys = list(static.polygons)
    motion = [ObstacleMotion() for _ in polys]
    names_ = list(static.names)
    for s in spans:
        if s.end <= s.start:
            continue
        polys.append(s.polygon.translated(-(s.stamp - t0) * np.asarray(s.velocity)))  # where it is at t0
        motion.append(ObstacleMotion(s.velocity, max(0.0, s.start - t0), s.end - t0))
        names_.append(s.name)
    dynamic = any(m != ObstacleMotion() for m in motion)
    return dataclasses.replace(
        scen,
        obstacles=tuple(polys),
        obstacle_motion=tuple(motion) if dynamic else (),
        obstacle_names=tuple(names_),
    )


def resample(times: FloatArray, states: FloatArray, grid: FloatArray) -> FloatArray:
    """States (len(grid), 3) linearly interpolated at ``grid`` (held outside the samples)."""
    out = np.empty((len(grid), 3))
    for k in range(3):
        out[:, k] = np.interp(grid, times, states[:, k])
    return out


def run_result(
    scen: Scenario,
    run: RecordedRun,
    kind: PlannerKind | str,
    dt: float,
    goal_tolerance: float,
    sample_period: float = 0.02,
    wall_s: float = 0.0,
    t_start: float | None = None,
) -> SimResult:
    """The :class:`SimResult` of a recorded run (times relative to ``t_start``, default: goal accepted).

    Raises
    ------
    ValueError
        When a robot has no pose in the recording.
    """
    ids = scen.ids
    empty = [i for i in ids if len(run.pose_times.get(i, ())) == 0]
    if empty:
        raise ValueError(f"the recording has no poses of {empty}")
    first = max(float(run.pose_times[i][0]) for i in ids)
    last = min(float(run.pose_times[i][-1]) for i in ids)
    t0 = t_start if t_start is not None else run.goal_accepted_at()
    t0 = first if t0 is None else min(max(t0, first), last)
    n = max(2, math.floor((last - t0) / sample_period) + 1)
    grid: FloatArray = t0 + sample_period * np.arange(n, dtype=float)
    grid[-1] = min(grid[-1], last)
    X = np.stack([resample(run.pose_times[i], run.pose_states[i], grid) for i in ids])
    goals_scen = scen
    st = run.last_status
    if st and st.get("goal") and st["goal"].get("goals"):
        g = {k: tuple(v) for k, v in st["goal"]["goals"].items() if k in ids}
        try:
            goals_scen = scen.with_goals(g)
        except ValueError:
            goals_scen = scen
    goals_scen = goals_scen.with_starts({rid: X[r, 0] for r, rid in enumerate(ids)})
    replans: list[ReplanRecord] = []
    seen: set[int] = set()
    by_t0 = sorted(run.plans)
    for s in run.statuses:
        rp = s.get("replan")
        if not rp or rp.get("seq") in seen:
            continue
        seen.add(int(rp["seq"]))
        t_plan = float(rp["t0"])
        if not (t0 <= t_plan <= last):
            continue
        k = int(np.searchsorted(by_t0, round(t_plan * 1e9)))
        cands = [by_t0[j] for j in (k - 1, k) if 0 <= j < len(by_t0)]
        near = [c for c in cands if abs(c * 1e-9 - t_plan) < 1e-3 and all(i in run.plans[c] for i in ids)]
        if not near:
            continue
        if len({run.plans[near[0]][i].shape for i in ids}) > 1:
            continue
        states = np.stack([run.plans[near[0]][i] for i in ids])
        plan = Plan(ids, t_plan - t0, dt, states, np.zeros((len(ids), states.shape[1] - 1, 2)))
        try:
            status = PlanStatus(rp.get("status"))
        except ValueError:
            continue
        replans.append(
            ReplanRecord(t_plan - t0, float(rp.get("solve_ms", 0.0)), status, rp.get("message", ""), plan)
        )
    T: FloatArray = np.asarray(grid - t0, dtype=float)
    spans = obstacle_tracks(run.obstacle_msgs, last)
    if spans or scen.dynamic:  # the file's moving obstacles are replaced by what was published
        goals_scen = with_recorded_obstacles(goals_scen, spans, t0)
    motion = [goals_scen.motion(k) for k in range(len(goals_scen.obstacles))]
    fig = trajectory_figures(
        T,
        X[:, :, :2],
        scen.radii,
        goals_scen.obstacles,
        scen.arena,
        scen.d_min,
        obstacle_velocities=np.array([m.velocity for m in motion]).reshape(-1, 2)
        if goals_scen.dynamic
        else None,
        obstacle_intervals=[(m.appears, m.disappears) for m in motion] if goals_scen.dynamic else None,
    )
    errors = np.linalg.norm(X[:, -1, :2] - goals_scen.goals, axis=1)
    reached = bool(np.all(errors <= goal_tolerance))
    return SimResult(
        scenario=goals_scen,
        planner=PlannerKind(kind),
        dt=dt,
        times=T,
        states=X,
        replans=replans,
        reached=reached,
        t_end=float(T[-1]),
        figures=fig,
        wall_s=wall_s,
    )
