"""The reactive baseline: ORCA (RVO2, through ``pyrvo``) along shortest-path guidance, on unicycles.

What a lab could set up in an afternoon, and what our planners are judged against
(``formation-bench --planner orca``):

* every control period (the scenario's ``sim.replan_period``) each robot's preferred velocity points
  at the next waypoint of its visibility-graph shortest path to its goal
  (:class:`~formation_planner.guide.Router`), at ``v_max``, slowing down over the last
  ``arrival_time_constant * v_max`` metres;
* ORCA (:class:`pyrvo.RVOSimulator`) turns the preferred velocities into collision-avoiding ones,
  with every robot a disc of radius ``max(radius, d_min / 2)`` (two discs that touch are exactly
  ``d_min`` apart, and a body keeps at least its own radius from obstacles), the obstacles as RVO2
  polygons and the arena as a bounding polygon;
* each robot tracks its ORCA velocity as a turn-rate-limited unicycle
  (:func:`track_velocity`: ``v_min <= v <= v_max``, ``|omega| <= omega_max``).

Moving and appearing obstacles (a dynamic scenario): RVO2's obstacles are static and cannot be
removed, so the ORCA simulator is built afresh every control step with the obstacles that exist then,
each moving one as the convex hull of where it is now and where it will be ``time_horizon_obstacles``
later (:func:`swept_polygon`: the region it sweeps within ORCA's obstacle horizon, so the robot keeps
clear of the way it is coming; RVO2 gives a robot the whole responsibility for an obstacle, which is
right for one that does not give way, whereas an obstacle modelled as an ORCA agent would be assumed
to take half); the guidance is re-routed around them every step too. The baseline knows each
obstacle's true velocity, as the planners do.

The simulated world is that of :func:`formation_planner.sim.simulate`: the same integration step and
exact unicycle integration, the same pose noise (measured poses feed ORCA and the tracking law) and
process noise drawn in the same order from the same seed, the same goal tolerance and time limit.

Entry points
------------
:class:`OrcaSettings`
    ORCA and tracking parameters (defaults; a mapping through
    :func:`formation_planner.config.from_mapping`).
:class:`OrcaController`
    One control step: measured poses in, ORCA velocities out.
:func:`track_velocity`
    Unicycle inputs that track a desired world-frame velocity (pure).
:func:`simulate_orca`
    A closed-loop run, returning a :class:`BaselineResult`.
:func:`baseline_report_dict`, :func:`baseline_run_view`
    Its ``report.json`` mapping (the layout of :func:`formation_planner.sim.report_dict`) and its
    :class:`~formation_planner.plotting.RunView` for the PNG and GIF of
    :func:`formation_planner.outputs.write_outputs`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .dynamics import integrate_exact
from .exceptions import FormationError
from .geometry import ConvexPolygon
from .guide import Router
from .planner import plan_duration_hint
from .plotting import RunView
from .safety import TrajectoryFigures
from .scenario import Limits, Scenario
from .settings import SimSettings
from .sim import TRAJECTORY_DECIMALS, at_goals, obstacles_dict

FloatArray = NDArray[np.float64]

#: The planner name of the baseline in reports and benchmark cases.
ORCA = "orca"


class BaselineUnavailable(FormationError, RuntimeError):
    """The ORCA baseline needs the ``pyrvo`` package (``pip install -e '.[bench]'``)."""


def _o(default: float, **meta: float) -> float:
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class OrcaSettings:
    """Parameters of the ORCA baseline.

    Attributes
    ----------
    time_horizon : float
        ORCA's time horizon against other robots, s: velocities are collision-free for this long.
    time_horizon_obstacles : float
        The same against obstacles and the arena, s.
    neighbor_distance : float
        Robots farther than this are ignored, m.
    max_neighbors : int
        At most this many neighbours per robot.
    radius_margin : float
        Added to every robot's ORCA radius ``max(radius, d_min / 2)``, m (0: the separation rule
        itself, as the issue's baseline was run).
    guide_margin : float
        The guidance routes a disc of the ORCA radius plus this around the obstacles, m.
    arrival_time_constant : float
        Preferred speed ``min(v_max, distance to goal / this)``, s.
    heading_gain : float
        Turn rate per heading error of the tracking law, 1/s (then clipped to ``omega_max``).
    """

    time_horizon: float = _o(2.0, gt=0.0)
    time_horizon_obstacles: float = _o(1.0, gt=0.0)
    neighbor_distance: float = _o(2.0, gt=0.0)
    max_neighbors: int = field(default=10, metadata={"ge": 1})
    radius_margin: float = _o(0.005, ge=0.0, le=0.2)
    guide_margin: float = _o(0.02, ge=0.0, le=0.5)
    arrival_time_constant: float = _o(0.5, gt=0.0)
    heading_gain: float = _o(4.0, gt=0.0)


def orca_radii(scenario: Scenario, margin: float = 0.0) -> FloatArray:
    """Each robot's ORCA disc radius ``max(radius, d_min / 2) + margin``, m (shape (R,))."""
    return np.asarray(np.maximum(scenario.radii, 0.5 * scenario.d_min) + margin)


def track_velocity(theta: float, u: FloatArray, limits: Limits, heading_gain: float) -> tuple[float, float]:
    """Unicycle inputs ``(v, omega)`` that track the world-frame velocity ``u`` from heading ``theta``.

    The robot turns towards ``u`` at ``heading_gain`` times the heading error (clipped to
    ``omega_max``) and drives at the part of ``|u|`` along its heading (``|u| cos(error)``, clipped to
    ``[v_min, v_max]``; with ``v_min < 0`` a robot facing away from ``u`` backs up towards it instead
    of turning round). A near-zero ``u`` (below 1 mm/s) stops the robot.
    """
    speed = float(math.hypot(u[0], u[1]))
    if speed < 1e-3:
        return 0.0, 0.0
    err = (math.atan2(u[1], u[0]) - theta + math.pi) % (2 * math.pi) - math.pi
    along = speed * math.cos(err)
    if along < 0 and limits.v_min < 0:  # back up, steering the rear towards u
        v = max(along, limits.v_min)
        err = (err + 2 * math.pi) % (2 * math.pi) - math.pi  # wrap(err + pi)
    else:
        v = min(max(along, 0.0), limits.v_max)
    w = min(max(heading_gain * err, -limits.omega_max), limits.omega_max)
    return float(v), float(w)


def swept_polygon(poly: ConvexPolygon, shift: FloatArray) -> ConvexPolygon:
    """The convex hull of ``poly`` and ``poly`` translated by ``shift`` (2,), m: the region a polygon
    moving in a straight line sweeps (Andrew's monotone chain over both sets of vertices)."""
    pts = np.concatenate([poly.vertices, poly.vertices + np.asarray(shift, dtype=float).reshape(1, 2)])
    if float(np.hypot(*shift)) < 1e-9:
        return poly
    order = sorted({(round(float(x), 12), round(float(y), 12)) for x, y in pts})

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in order:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-15:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(order):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-15:
            upper.pop()
        upper.append(p)
    return ConvexPolygon.from_vertices(lower[:-1] + upper[:-1])  # counter-clockwise


class OrcaController:
    """ORCA velocities for every robot of a scenario, one control step at a time.

    Parameters
    ----------
    scenario : Scenario
    settings : OrcaSettings, optional
    period : float, optional
        Control period, s (default: ``scenario.sim.replan_period``); ORCA's own time step.

    Raises
    ------
    BaselineUnavailable
        When ``pyrvo`` is not installed.
    """

    def __init__(
        self, scenario: Scenario, settings: OrcaSettings | None = None, period: float | None = None
    ) -> None:
        try:
            import pyrvo
        except ImportError as ex:  # pragma: no cover - depends on the install
            raise BaselineUnavailable(
                f"the ORCA baseline needs pyrvo ({ex}); install it with pip install -e '.[bench]'"
            ) from None
        self._pyrvo = pyrvo
        self.scenario = scenario
        self.settings = settings or OrcaSettings()
        self.period = float(period if period is not None else scenario.sim.replan_period)
        self.radii = orca_radii(scenario, self.settings.radius_margin)
        self.goals = scenario.goals
        self._sim: Any = None
        self._routers: dict[float, Router] = {}
        self._build(scenario.world_at(0.0).polygons if scenario.dynamic else scenario.obstacles)
        self.preferred = np.zeros((len(scenario.robots), 2))
        self.last_orca_ms = 0.0  # wall-clock time of the last RVO2 step alone

    def _build(self, obstacles: tuple[ConvexPolygon, ...]) -> None:
        """A fresh RVO2 simulator with the robots, ``obstacles`` and the arena, and the guidance."""
        s, scenario = self.settings, self.scenario
        v_max = scenario.limits.v_max
        sim = self._pyrvo.RVOSimulator()
        sim.set_time_step(self.period)
        sim.set_agent_defaults(
            s.neighbor_distance, s.max_neighbors, s.time_horizon, s.time_horizon_obstacles, 0.1, v_max
        )
        for k, rob in enumerate(scenario.robots):
            i = sim.add_agent((rob.start[0], rob.start[1]))
            assert i == k
            sim.set_agent_radius(i, float(self.radii[k]))
            sim.set_agent_max_speed(i, v_max)
        for o in obstacles:  # ConvexPolygon vertices are counter-clockwise, as RVO2 wants
            sim.add_obstacle([(float(x), float(y)) for x, y in o.vertices])
        a = scenario.arena  # the floor as a bounding ("negative", clockwise) obstacle
        sim.add_obstacle([(a.x_min, a.y_min), (a.x_min, a.y_max), (a.x_max, a.y_max), (a.x_max, a.y_min)])
        sim.process_obstacles()
        self._sim = sim
        # One router per distinct ORCA radius (robots of one size share a visibility graph).
        self._routers = {
            float(r): Router(obstacles, scenario.arena, float(r) + s.guide_margin)
            for r in np.unique(self.radii)
        }

    def obstacles_at(self, t: float) -> tuple[ConvexPolygon, ...]:
        """What ORCA avoids at ``t`` (s): the obstacles that exist then, each moving one swept over
        ``time_horizon_obstacles`` (:func:`swept_polygon`)."""
        w = self.scenario.world_at(t)
        tau = self.settings.time_horizon_obstacles
        return tuple(
            swept_polygon(p, tau * v) if np.any(v != 0.0) else p
            for p, v in zip(w.polygons, w.velocities, strict=True)
        )

    def preferred_velocities(self, positions: FloatArray) -> FloatArray:
        """Preferred velocity of each robot (R, 2): to its next waypoint, slowing near its goal, m/s."""
        P = np.asarray(positions, dtype=float)[:, :2]
        out = np.zeros_like(P)
        v_max = self.scenario.limits.v_max
        tau = self.settings.arrival_time_constant
        for rad, router in self._routers.items():
            idx = np.flatnonzero(np.isclose(self.radii, rad))
            targets, remaining = router.waypoints(P[idx], self.goals[idx])
            d = targets - P[idx]
            n = np.linalg.norm(d, axis=1)
            speed = np.minimum(v_max, remaining / tau)
            out[idx] = np.where(n[:, None] > 1e-9, d / np.maximum(n, 1e-9)[:, None] * speed[:, None], 0.0)
        return out

    def step(self, poses: FloatArray, velocities: FloatArray, t: float = 0.0) -> FloatArray:
        """ORCA velocities (R, 2) for measured ``poses`` (R, 3) and current world-frame ``velocities``
        (R, 2), m/s, at time ``t`` (s: where the moving obstacles are)."""
        if self.scenario.dynamic:
            self._build(self.obstacles_at(t))
        pref = self.preferred_velocities(poses)
        self.preferred = pref
        for i in range(len(pref)):
            self._sim.set_agent_position(i, (float(poses[i, 0]), float(poses[i, 1])))
            self._sim.set_agent_velocity(i, (float(velocities[i, 0]), float(velocities[i, 1])))
            self._sim.set_agent_pref_velocity(i, (float(pref[i, 0]), float(pref[i, 1])))
        t0 = time.perf_counter()
        self._sim.do_step()
        self.last_orca_ms = (time.perf_counter() - t0) * 1e3
        return np.array([self._sim.get_agent_velocity(i).to_tuple() for i in range(len(pref))])


@dataclass(frozen=True)
class OrcaUpdate:
    """One control step of the baseline."""

    t: float  # s, simulated time
    compute_ms: float  # wall-clock time of the control step (guidance + RVO2), all robots together
    orca_ms: float  # the RVO2 step alone
    velocities: FloatArray  # (R, 2) ORCA velocities, m/s


@dataclass(frozen=True, eq=False)
class BaselineResult:
    """A finished baseline run (the arrays of :class:`formation_planner.sim.SimResult`)."""

    scenario: Scenario
    settings: OrcaSettings
    sim: SimSettings
    times: FloatArray  # (T,) s
    states: FloatArray  # (R, T, 3) true poses
    updates: list[OrcaUpdate]
    reached: bool
    t_end: float
    figures: TrajectoryFigures
    wall_s: float
    planner: str = ORCA

    @property
    def compute_ms(self) -> FloatArray:
        return np.array([u.compute_ms for u in self.updates])

    @property
    def final_errors(self) -> FloatArray:
        return np.asarray(np.linalg.norm(self.states[:, -1, :2] - self.scenario.goals, axis=1))


def simulate_orca(
    scenario: Scenario, settings: OrcaSettings | None = None, sim: SimSettings | None = None
) -> BaselineResult:
    """Run ``scenario`` closed loop with the ORCA baseline to its goals (or its time limit).

    Parameters
    ----------
    scenario : Scenario
    settings : OrcaSettings, optional
    sim : SimSettings, optional
        Defaults to ``scenario.sim`` (step, noise, seed, goal tolerance, time limit as for the planners).
    """
    s = sim or scenario.sim
    ctrl = OrcaController(scenario, settings, s.replan_period)
    lim = scenario.limits
    rng = np.random.default_rng(s.seed)
    R = len(scenario.robots)
    t_max = s.t_max if s.t_max is not None else plan_duration_hint(scenario)
    state = scenario.starts.copy()
    steps_per_replan = max(1, round(s.replan_period / s.step))
    steps_per_sample = max(1, round(s.sample_period / s.step))
    times: list[float] = [0.0]
    samples: list[FloatArray] = [state.copy()]
    updates: list[OrcaUpdate] = []
    goals = scenario.goals
    u = np.zeros((R, 2))
    vel = np.zeros((R, 2))  # world-frame velocity of the last command
    wall0 = time.perf_counter()
    reached = False
    for i in range(math.ceil(t_max / s.step)):
        t = i * s.step
        measured = state.copy()
        if s.pose_noise > 0:  # the simulator's noise model, drawn in its order
            measured[:, :2] += rng.normal(0.0, s.pose_noise, (R, 2))
            measured[:, 2] += rng.normal(0.0, s.pose_noise / 0.1, R)
        if i % steps_per_replan == 0:
            t0 = time.perf_counter()
            u = ctrl.step(measured, vel, t)
            updates.append(OrcaUpdate(t, (time.perf_counter() - t0) * 1e3, ctrl.last_orca_ms, u.copy()))
        v = np.zeros(R)
        w = np.zeros(R)
        for r in range(R):
            v[r], w[r] = track_velocity(float(measured[r, 2]), u[r], lim, ctrl.settings.heading_gain)
        vel = np.stack([v * np.cos(state[:, 2]), v * np.sin(state[:, 2])], axis=1)
        state = integrate_exact(state, v, w, s.step)
        if s.process_noise > 0:
            state[:, :2] += (
                rng.normal(0.0, s.process_noise * math.sqrt(s.step), (R, 2)) * (np.abs(v) > 0)[:, None]
            )
        done = at_goals(state, goals, s.goal_tolerance)
        if (i + 1) % steps_per_sample == 0 or bool(np.all(done)):
            times.append((i + 1) * s.step)
            samples.append(state.copy())
        if bool(np.all(done)):
            reached = True
            break
    T = np.array(times)
    X = np.stack(samples, axis=1)
    from .sim import run_figures  # moving obstacles judged where they truly are

    fig = run_figures(scenario, T, X)
    return BaselineResult(
        scenario=scenario,
        settings=ctrl.settings,
        sim=s,
        times=T,
        states=X,
        updates=updates,
        reached=reached,
        t_end=float(T[-1]),
        figures=fig,
        wall_s=time.perf_counter() - wall0,
    )


def _opt_round(v: float, nd: int = 4) -> float | None:
    return round(v, nd) if math.isfinite(v) else None


def baseline_report_dict(res: BaselineResult) -> dict[str, Any]:
    """The ``report.json`` of a baseline run, in the layout of :func:`formation_planner.sim.report_dict`
    (``planner: "orca"``; every control step is a replan with status ``"orca"``)."""
    scen = res.scenario
    robots = []
    for r, rob in enumerate(scen.robots):
        traj = np.column_stack([res.times, res.states[r]])
        robots.append(
            {
                "id": rob.id,
                "radius": rob.radius,
                "orca_radius": float(orca_radii(scen, res.settings.radius_margin)[r]),
                "start": [float(v) for v in rob.start],
                "goal": [float(rob.goal[0]), float(rob.goal[1])],
                "trajectory": np.round(traj, TRAJECTORY_DECIMALS).tolist(),
            }
        )
    a = scen.arena
    ms = res.compute_ms
    f = res.figures
    summary = {
        "reached": bool(res.reached),
        "t_end_s": round(res.t_end, 3),
        "final_goal_error_m": {
            rob.id: round(float(e), 4) for rob, e in zip(scen.robots, res.final_errors, strict=True)
        },
        "max_final_goal_error_m": round(float(res.final_errors.max()), 4),
        "min_obstacle_clearance_m": _opt_round(f.min_obstacle_clearance_m),
        "min_robot_distance_m": _opt_round(f.min_robot_distance_m),
        "obstacle_collisions": f.obstacle_collisions,
        "robot_collisions": f.robot_collisions,
        "arena_exits": f.arena_exits,
        "collisions": f.collisions,
        "replans": len(res.updates),
        "solve_ms": {
            "median": round(float(np.median(ms)), 4) if len(ms) else None,
            "p95": round(float(np.percentile(ms, 95)), 4) if len(ms) else None,
            "max": round(float(ms.max()), 4) if len(ms) else None,
        },
        "status_counts": {ORCA: len(res.updates)},
        "wall_s": round(res.wall_s, 2),
    }
    return {
        "scenario": scen.name,
        "planner": ORCA,
        "dt": res.sim.replan_period,
        "d_min": scen.d_min,
        "arena": {"x": [a.x_min, a.x_max], "y": [a.y_min, a.y_max]},
        "formation": {
            "leader": scen.formation.leader,
            "offsets": {k: list(v) for k, v in scen.formation.offsets.items()},
        },
        "robots": robots,
        **obstacles_dict(scen),
        "replans": [
            {
                "t": round(u.t, 4),
                "solve_ms": round(u.compute_ms, 4),
                "orca_ms": round(u.orca_ms, 4),
                "status": ORCA,
            }
            for u in res.updates
        ],
        "orca_settings": {k: getattr(res.settings, k) for k in res.settings.__dataclass_fields__},
        "summary": summary,
    }


def baseline_run_view(res: BaselineResult, preview_s: float = 1.0) -> RunView:
    """The figures' view of a baseline run; each control step's "plan" is the straight line the ORCA
    velocity would drive over ``preview_s`` seconds (what the robots intend, for the animation)."""
    scen = res.scenario
    plans: list[tuple[float, FloatArray]] = []
    k = np.searchsorted(res.times, [u.t for u in res.updates], side="right") - 1
    for u, j in zip(res.updates, k, strict=True):
        p0 = res.states[:, max(int(j), 0)]
        p1 = p0.copy()
        p1[:, :2] += u.velocities * preview_s
        plans.append((u.t, np.stack([p0, p1], axis=1)))
    return RunView(
        title=f"{scen.name} - {ORCA} (baseline)",
        ids=scen.ids,
        radii=scen.radii,
        goals=scen.goals,
        arena=scen.arena,
        obstacles=scen.obstacles,
        times=res.times,
        states=res.states,
        leader=scen.formation.leader,
        plans=plans,
        obstacle_velocities=np.array([scen.motion(k).velocity for k in range(len(scen.obstacles))]).reshape(
            -1, 2
        )
        if scen.dynamic
        else None,
        obstacle_intervals=[
            (scen.motion(k).appears, scen.motion(k).disappears) for k in range(len(scen.obstacles))
        ]
        if scen.dynamic
        else None,
    )


def main(argv: list[str] | None = None) -> int:
    """``python -m formation_planner.baseline SCENARIO.yaml --out DIR``: one ORCA run, the options and
    outputs of ``formation-sim`` (exit 0: reached without collision, 1: otherwise, 2: bad input)."""
    import dataclasses
    import sys

    from .cli.sim import build_parser
    from .outputs import summary_text, write_outputs
    from .scenario import load_scenario

    # formation-sim's options (its --planner and any --deterministic are meaningless here, ignored).
    p = build_parser()
    p.prog = "python -m formation_planner.baseline"
    p.description = main.__doc__
    args = p.parse_args(argv)
    try:
        scen = load_scenario(args.scenario)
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
        sim = dataclasses.replace(scen.sim, **over) if over else scen.sim
        sim.validate("sim")
        res = simulate_orca(scen, sim=sim)
        report = baseline_report_dict(res)
        write_outputs(report, baseline_run_view(res), args.out, png=not args.no_png, gif=not args.no_gif)
    except FormationError as ex:
        print(f"{p.prog}: {ex}", file=sys.stderr)
        return 2
    if not args.quiet:
        print(summary_text(report))
    s = report["summary"]
    return 0 if s["reached"] and s["collisions"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
