"""Headless closed-loop simulation: replanning on simulated unicycle robots until the goals are reached.

Entry points
------------
:func:`simulate`
    Run a scenario with a planner: every ``replan_period`` the planner gets the (noisy) measured poses;
    between replans each robot tracks its plan with the JetBot driver's controller
    (:func:`jetbot_driver.controller.tracking_command`) and moves as an exact unicycle (optional
    process noise, :func:`add_process_noise`). Returns a :class:`SimResult`.
:func:`report_dict`
    The ``report.json`` structure of a run.

The planner runs synchronously: simulated time stands still while it solves, so the run is the same
whatever the machine's speed, except where a wall-clock time limit cuts a solve short.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from jetbot_driver.barrier import BarrierWorld, Discs, VelocityTracker, ccw, filter_commands
from jetbot_driver.controller import TrackingGains, VelocityLimits, reference_at, tracking_command

from .dynamics import integrate_exact
from .plan import Plan, PlanStatus
from .planner import Planner, make_planner, plan_duration_hint
from .receding import RecedingPlanner
from .safety import TrajectoryFigures, trajectory_figures
from .scenario import Scenario
from .settings import PlannerKind, SimSettings

FloatArray = NDArray[np.float64]

#: Decimals of the positions, headings and times of a report's trajectories (0.01 mm).
TRAJECTORY_DECIMALS = 5


def at_goals(state: FloatArray, goals: FloatArray, tolerance: float) -> NDArray[np.bool_]:
    """Which robots of ``state`` (R, 3) are closer than ``tolerance`` to their ``goals`` (R, 2), judged
    on the positions as a report records them (rounded to :data:`TRAJECTORY_DECIMALS`): a run must
    not stop as reached on a sample that, read back from its report, is 0.01 mm outside the goal
    tolerance (seen once in a fresh-clone test run)."""
    p = np.round(state[:, :2], TRAJECTORY_DECIMALS)
    return np.asarray(np.linalg.norm(p - goals, axis=1) < tolerance)


@dataclass(frozen=True)
class SimFault:
    """Robot ``robot`` drives at ``(v, omega)`` (m/s, rad/s) from ``start`` to ``end`` (s), whatever
    its plan and its safety filter say: a runaway robot, or one pushed by hand."""

    robot: str
    start: float
    end: float = math.inf
    v: float = 0.0
    omega: float = 0.0


@dataclass(frozen=True)
class ReplanRecord:
    """One replan of a run."""

    t: float  # s, simulated time
    solve_ms: float  # wall-clock time of the replan
    status: PlanStatus
    message: str
    plan: Plan
    stats: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class SimResult:
    """A finished run.

    Attributes
    ----------
    times : ndarray, shape (T,)
        Sample times, s (every ``sample_period``).
    states : ndarray, shape (R, T, 3)
        True robot poses at those times.
    reached : bool
        Every robot within ``goal_tolerance`` of its goal at the end.
    t_end : float
        Simulated time at the end of the run, s.
    """

    scenario: Scenario
    planner: PlannerKind
    dt: float
    times: FloatArray
    states: FloatArray
    replans: list[ReplanRecord]
    reached: bool
    t_end: float
    figures: TrajectoryFigures
    wall_s: float
    barrier_steps: int = 0  # control steps in which the safety filter changed some robot's command
    steps: int = 0  # control steps simulated
    uncontrolled_seen: tuple[str, ...] = ()  # robots the watch found not following their plans
    tracking_error_m: FloatArray = field(default_factory=lambda: np.zeros(0))  # per robot and step, m

    @property
    def solve_ms(self) -> FloatArray:
        return np.array([r.solve_ms for r in self.replans])

    @property
    def final_errors(self) -> FloatArray:
        """Distance of each robot from its goal at the end, m."""
        return np.asarray(np.linalg.norm(self.states[:, -1, :2] - self.scenario.goals, axis=1))

    def status_counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for r in self.replans:
            out[r.status.value] = out.get(r.status.value, 0) + 1
        return out


class _Progress:
    """A one-line progress bar on stderr for runs longer than a couple of seconds."""

    def __init__(self, total: float, enabled: bool) -> None:
        self.total = total
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self.last = 0.0
        self.shown = False

    def update(self, t: float, done: int, n: int) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.t0 < 2.0 or now - self.last < 0.5:
            return
        self.last = now
        frac = min(1.0, t / self.total) if self.total > 0 else 1.0
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        msg = f"\r[{bar}] sim t={t:6.1f} s  robots at goal {done}/{n}  wall {now - self.t0:5.1f} s"
        if sys.stderr.isatty():
            sys.stderr.write(msg)
        elif int(frac * 10) != int(getattr(self, "_decile", -1)):
            self._decile = int(frac * 10)
            sys.stderr.write(msg.strip("\r") + "\n")
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown and sys.stderr.isatty():
            sys.stderr.write("\n")


def barrier_world(scenario: Scenario, t: float = 0.0) -> BarrierWorld:
    """The safety filter's view of a scenario at time ``t``: the obstacles there then (CCW vertices)
    with their velocities, the arena and ``d_min``."""
    a = scenario.arena
    w = scenario.world_at(t)
    return BarrierWorld(
        tuple(ccw(o.vertices) for o in w.polygons),
        (a.x_min, a.x_max, a.y_min, a.y_max),
        scenario.d_min,
        w.velocities if w.moving else None,
    )


def add_process_noise(state: FloatArray, v: FloatArray, s: SimSettings, rng: np.random.Generator) -> None:
    """Add one integration step's process noise to the poses ``state`` (P, 3) in place.

    Position: ``N(0, process_noise^2 step)`` per coordinate; heading: ``N(0, process_noise_heading^2
    step)``; to robots that move (``v != 0``) only, unless ``process_noise_at_rest``. (Nothing is
    drawn for a zero standard deviation, so runs without heading noise keep their random streams.)
    """
    P = state.shape[0]
    gate = None if s.process_noise_at_rest else (np.abs(v) > 0)
    if s.process_noise > 0:
        dp = rng.normal(0.0, s.process_noise * math.sqrt(s.step), (P, 2))
        state[:, :2] += dp if gate is None else dp * gate[:, None]
    if s.process_noise_heading > 0:
        dth = rng.normal(0.0, s.process_noise_heading * math.sqrt(s.step), P)
        state[:, 2] += dth if gate is None else dth * gate


def simulate(
    scenario: Scenario,
    planner: Planner | None = None,
    kind: PlannerKind | str | None = None,
    settings: SimSettings | None = None,
    gains: TrackingGains | None = None,
    progress: bool = False,
    on_replan: Callable[[ReplanRecord], None] | None = None,
    faults: Sequence[SimFault] = (),
    watch: bool | None = None,
) -> SimResult:
    """Run ``scenario`` closed loop to its goals (or its time limit).

    Parameters
    ----------
    scenario : Scenario
    planner : Planner, optional
        Defaults to :func:`~formation_planner.planner.make_planner` of ``kind``.
    kind : PlannerKind, optional
        Planner kind when ``planner`` is not given (default: the scenario's).
    settings : SimSettings, optional
        Defaults to ``scenario.sim``.
    gains : TrackingGains, optional
        Controller gains of the simulated robots.
    progress : bool
        Show a progress bar on stderr when the run takes more than two seconds.
    on_replan : callable, optional
        Called with each :class:`ReplanRecord`.
    faults : sequence of SimFault
        Robots that stop following their plans for a while (a frozen driver, a robot pushed by hand).
        With faults the run also watches every robot as the planner node does
        (:class:`~formation_planner.ros.tracking.TrackingMonitor`) and tells the planner which robots
        are uncontrolled (:meth:`~formation_planner.receding.RecedingPlanner.set_uncontrolled`).
    watch : bool, optional
        Watch the robots that way (default: when there are faults).
    """
    pl = planner if planner is not None else make_planner(scenario, kind)
    monitor = None
    if watch if watch is not None else bool(faults):
        from .ros.tracking import TrackingMonitor  # pure (no ROS): the node's own watch

        monitor = TrackingMonitor(scenario.ids)
    fault_of: dict[int, list[SimFault]] = {}
    for f in faults:
        fault_of.setdefault(scenario.ids.index(f.robot), []).append(f)
    unc_seen: set[str] = set()
    s = settings or scenario.sim
    g = gains or TrackingGains()
    lim = VelocityLimits(scenario.limits.v_max, scenario.limits.omega_max, scenario.limits.v_min)
    rng = np.random.default_rng(s.seed)
    R = len(scenario.robots)
    t_max = s.t_max if s.t_max is not None else plan_duration_hint(scenario)
    state = scenario.starts.copy()
    steps_per_replan = max(1, round(s.replan_period / s.step))
    steps_per_sample = max(1, round(s.sample_period / s.step))
    times: list[float] = [0.0]
    samples: list[FloatArray] = [state.copy()]
    replans: list[ReplanRecord] = []
    goals = scenario.goals
    plan: Plan | None = None
    bar = _Progress(t_max, progress)
    world = barrier_world(scenario)
    tracker = VelocityTracker(s.velocity_window)
    own = np.arange(R)
    barrier_steps = 0
    track_err: list[float] = []  # true position against the plan's reference, every robot and step, m
    wall0 = time.perf_counter()
    n_steps = math.ceil(t_max / s.step)
    reached = False
    i = 0
    for i in range(n_steps):
        t = i * s.step
        measured = state.copy()
        if s.pose_noise > 0:
            measured[:, :2] += rng.normal(0.0, s.pose_noise, (R, 2))
            measured[:, 2] += rng.normal(0.0, s.pose_noise / 0.1, R)
        if scenario.dynamic:
            world = barrier_world(scenario, t)
        if i % steps_per_replan == 0:
            if scenario.dynamic and isinstance(pl, RecedingPlanner):
                pl.set_world(scenario.world_at(t))  # what the camera and the obstacle topic would say
            if monitor is not None and isinstance(pl, RecedingPlanner):
                for r, rid in enumerate(scenario.ids):
                    monitor.on_pose(rid, t, float(measured[r, 0]), float(measured[r, 1]))
                monitor.evaluate(t)
                vel = monitor.velocities()
                unc_seen |= set(vel)
                pl.set_uncontrolled(
                    {rid: (measured[scenario.ids.index(rid), :2], v) for rid, v in vel.items()}
                )
            res = pl.plan(t, measured)
            plan = res.plan
            if monitor is not None:
                for r, rid in enumerate(scenario.ids):
                    monitor.on_plan(rid, plan.times, plan.states[r, :, :2], t)
            rec = ReplanRecord(t, res.solve_time_s * 1e3, res.status, res.message, res.plan, dict(res.stats))
            replans.append(rec)
            if on_replan is not None:
                on_replan(rec)
        assert plan is not None
        times_p = plan.times
        v = np.zeros(R)
        w = np.zeros(R)
        for r in range(R):
            ref, vr, wr = reference_at(times_p, plan.states[r], plan.inputs[r], t)
            v[r], w[r] = tracking_command(measured[r], ref, vr, wr, g, lim)
            track_err.append(float(np.hypot(state[r, 0] - ref[0], state[r, 1] - ref[1])))
        # Every robot's driver filters its command on the measured poses (its own and the others').
        tracker.add(t, measured[:, :2])
        others = Discs.robots(measured[:, :2], tracker.velocities(), scenario.d_min)
        safe = filter_commands(
            measured, v, w, scenario.radii, world, others, lim.v_min, lim.v_max, s.barrier, own
        )
        barrier_steps += int(np.any(safe.modified))
        v, w = safe.v.copy(), safe.omega.copy()
        for r, fs in fault_of.items():  # a robot out of control ignores its plan and its filter
            for f in fs:
                if f.start <= t < f.end:
                    v[r], w[r] = f.v, f.omega
        state = integrate_exact(state, v, w, s.step)
        add_process_noise(state, v, s, rng)
        done = at_goals(state, goals, s.goal_tolerance)
        if (i + 1) % steps_per_sample == 0 or bool(np.all(done)):
            times.append((i + 1) * s.step)
            samples.append(state.copy())
        bar.update(t, int(done.sum()), R)
        if bool(np.all(done)):
            reached = True
            break
    bar.close()
    T = np.array(times)
    X = np.stack(samples, axis=1)
    fig = run_figures(scenario, T, X)
    return SimResult(
        scenario=scenario,
        planner=pl.kind,
        dt=pl.dt,
        times=T,
        states=X,
        replans=replans,
        reached=reached,
        t_end=float(T[-1]),
        figures=fig,
        wall_s=time.perf_counter() - wall0,
        barrier_steps=barrier_steps,
        steps=i + 1,
        uncontrolled_seen=tuple(sorted(unc_seen)),
        tracking_error_m=np.asarray(track_err),
    )


def run_figures(scenario: Scenario, times: FloatArray, states: FloatArray) -> TrajectoryFigures:
    """Safety figures of a run's states (R, T, 3), against the obstacles where each is at every
    instant (moving ones move, those that appear count from then)."""
    motion = [scenario.motion(k) for k in range(len(scenario.obstacles))]
    return trajectory_figures(
        times,
        states[:, :, :2],
        scenario.radii,
        scenario.obstacles,
        scenario.arena,
        scenario.d_min,
        obstacle_velocities=np.array([m.velocity for m in motion]).reshape(-1, 2)
        if scenario.dynamic
        else None,
        obstacle_intervals=[(m.appears, m.disappears) for m in motion] if scenario.dynamic else None,
    )


def summary_dict(res: SimResult) -> dict[str, Any]:
    """The ``summary`` block of ``report.json``."""
    ms = res.solve_ms
    f = res.figures
    return {
        "reached": bool(res.reached),
        "t_end_s": round(res.t_end, 3),
        "final_goal_error_m": {
            r.id: round(float(e), 4) for r, e in zip(res.scenario.robots, res.final_errors, strict=True)
        },
        "max_final_goal_error_m": round(float(res.final_errors.max()), 4),
        "min_obstacle_clearance_m": round(f.min_obstacle_clearance_m, 4)
        if math.isfinite(f.min_obstacle_clearance_m)
        else None,
        "min_robot_distance_m": round(f.min_robot_distance_m, 4)
        if math.isfinite(f.min_robot_distance_m)
        else None,
        "obstacle_collisions": f.obstacle_collisions,
        "robot_collisions": f.robot_collisions,
        "arena_exits": f.arena_exits,
        "collisions": f.collisions,
        "replans": len(res.replans),
        "solve_ms": {
            "median": round(float(np.median(ms)), 2) if len(ms) else None,
            "p95": round(float(np.percentile(ms, 95)), 2) if len(ms) else None,
            "max": round(float(ms.max()), 2) if len(ms) else None,
        },
        "status_counts": res.status_counts(),
        "barrier_active_fraction": round(res.barrier_steps / max(res.steps, 1), 4),
        "tracking_error_m": {
            q: round(float(np.percentile(res.tracking_error_m, p)), 4) if res.tracking_error_m.size else None
            for q, p in (("median", 50), ("p99", 99), ("max", 100))
        },
        "wall_s": round(res.wall_s, 2),
    }


def obstacles_dict(scen: Scenario) -> dict[str, Any]:
    """The ``obstacles`` (vertices at time 0) and ``obstacle_motion`` blocks of ``report.json``."""
    return {
        "obstacles": [np.round(o.vertices, 6).tolist() for o in scen.obstacles],
        "obstacle_motion": [
            {
                "velocity": list(scen.motion(k).velocity),
                "appears": scen.motion(k).appears,
                "disappears": scen.motion(k).disappears if math.isfinite(scen.motion(k).disappears) else None,
            }
            for k in range(len(scen.obstacles))
        ],
    }


def report_dict(res: SimResult) -> dict[str, Any]:
    """The ``report.json`` of a run: scenario, planner, robots with trajectories, obstacles, replans."""
    scen = res.scenario
    robots = []
    for r, rob in enumerate(scen.robots):
        traj = np.column_stack([res.times, res.states[r]])
        robots.append(
            {
                "id": rob.id,
                "radius": rob.radius,
                "start": [float(v) for v in rob.start],
                "goal": [float(rob.goal[0]), float(rob.goal[1])],
                "trajectory": np.round(traj, TRAJECTORY_DECIMALS).tolist(),
            }
        )
    a = scen.arena
    return {
        "scenario": scen.name,
        "planner": res.planner.value,
        "dt": res.dt,
        "d_min": scen.d_min,
        "arena": {"x": [a.x_min, a.x_max], "y": [a.y_min, a.y_max]},
        "formation": {
            "leader": scen.formation.leader,
            "offsets": {k: list(v) for k, v in scen.formation.offsets.items()},
        },
        "robots": robots,
        **obstacles_dict(scen),
        "replans": [
            {"t": round(r.t, 4), "solve_ms": round(r.solve_ms, 3), "status": r.status.value}
            for r in res.replans
        ],
        "summary": summary_dict(res),
    }
