"""Typed settings of the planners and the simulator (defaults here, overrides from YAML).

Each dataclass is frozen and built from YAML by :func:`formation_planner.config.from_mapping`, which
rejects unknown keys and out-of-range values using the ``ge``/``gt``/``le``/``lt`` metadata below.
A scenario file overrides them under ``planner:`` and ``sim:``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

from jetbot_driver.barrier import BarrierSettings
from jetbot_driver.controller import TrackingGains

from .exceptions import ScenarioError


class PlannerKind(str, Enum):
    """Which trajectory optimiser a :class:`~formation_planner.planner.Planner` runs."""

    MILP = "milp"
    CCILQ = "ccilq"


def _f(default: float, **meta: float) -> float:
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class ReactiveSettings:
    """Settings of the reactive mode.

    Attributes
    ----------
    horizon : float
        Length of a reactive plan, s (padded at rest to the planner's horizon).
    speeds : int
        Candidate speeds, evenly spaced over ``[v_min, v_max]`` (plus the speed that stops on the
        carrot).
    turn_rates : int
        Candidate turn rates, evenly spaced over ``[-omega_max, omega_max]`` (plus the one that turns
        straight at the carrot).
    lookahead : float
        Distance of the carrot ahead of the robot's projection on its path, m.
    proximity : float
        Robots closer than ``d_min`` plus this are penalised (quadratically), m.
    proximity_weight : float
        Weight of that penalty, per m (of the carrot-distance cost) per m^2.
    right_bias : float
        Cost per metre of sideways motion to the left of the carrot direction (the keep-right rule).
    keep_right : float
        The carrot's turn to the right while a robot blocks the way ahead, rad.
    block_range : float
        A robot within this distance ahead (in a 90-degree cone around the carrot) blocks the way, m.
    heading_weight : float
        Cost per radian of heading error, at the end of a step, from the safe descent direction (the
        best safe straight probe towards the carrot), m/rad: makes a robot that cannot move straight
        at its carrot turn to where it can go.
    turn_weight : float
        Cost per rad/s of turn rate, m s/rad (no needless turning).
    arrive : float
        Within this path length of its goal a robot no longer turns towards it, m.
    decision_period : float
        A decision (one input per robot) holds for this long, whole plan steps (at least one), s: the
        plan keeps its step, fewer decisions cost less; each decision's steps are checked as their
        chord with the clearance widened by the chord's sagitta.
    """

    horizon: float = field(default=1.2, metadata={"gt": 0.0, "le": 60.0})
    speeds: int = field(default=4, metadata={"ge": 2, "le": 50})
    turn_rates: int = field(default=7, metadata={"ge": 3, "le": 101})
    probes: int = field(default=12, metadata={"ge": 4, "le": 128})
    lookahead: float = field(default=0.3, metadata={"gt": 0.0, "le": 5.0})
    turn_cost: float = field(default=0.3, metadata={"ge": 0.0})
    turn_in_place: float = field(default=1.2, metadata={"gt": 0.0, "le": 3.2})
    proximity: float = field(default=0.1, metadata={"ge": 0.0, "le": 5.0})
    proximity_weight: float = field(default=0.2, metadata={"ge": 0.0})
    right_bias: float = field(default=0.05, metadata={"ge": 0.0, "le": 10.0})
    keep_right: float = field(default=0.8, metadata={"ge": 0.0, "le": 1.6})
    block_reach: float = field(default=0.3, metadata={"ge": 0.0, "le": 5.0})
    arrive: float = field(default=0.01, metadata={"ge": 0.0})
    decision_period: float = field(default=0.2, metadata={"gt": 0.0, "le": 2.0})
    give_way_reach: float = field(default=3.0, metadata={"gt": 0.0, "le": 20.0})
    give_way_margin: float = field(default=0.06, metadata={"ge": 0.0, "le": 1.0})
    give_way_radius: float = field(default=1.5, metadata={"gt": 0.0, "le": 5.0})
    give_way_timeout: float = field(default=20.0, metadata={"gt": 0.0})


@dataclass(frozen=True)
class RecedingSettings:
    """What every receding-horizon planner shares (the base of :class:`MilpSettings` and
    :class:`CcilqSettings`, which override the defaults that differ).

    Attributes
    ----------
    dt : float
        Plan step, s.
    discretisation : str
        ``midpoint`` (heading at mid-step, second order) or ``euler`` (the seed's eq. 5 and 14). The
        Euler chord of a turning robot misses its arc by about ``v dt sin(omega dt / 2)``.
    horizon : int
        Plan length in steps (the plan covers ``horizon * dt`` seconds).
    time_limit : float
        Hard wall-clock budget per replan, s. The planner returns within it (plus a few ms to package
        the answer); without a verified answer by then it takes the reactive mode. Ignored with
        ``deterministic`` (work limits instead).
    deterministic : bool
        Replace every wall-clock limit by a work limit (solver iterations, LP re-solves, node counts),
        so that a scenario gives the same trajectory on any machine, however loaded. Tests use it;
        the ROS node keeps the wall-clock limit (and its own deadline) as the real-time guard.
    safety_margin : float
        Clearance added to every obstacle inflation and to ``d_min`` (per robot of a pair) while
        planning, m: it absorbs the tracking error of the real robot between plan samples.
    hard_margin : float
        The part of ``safety_margin`` that is a hard constraint whenever the current pose allows it, m;
        the rest is soft (penalised).
    margin_ramp : float
        The soft margin grows from ``hard_margin`` to ``safety_margin`` over this time along the plan,
        s: the tracking error it absorbs grows with prediction time, and a robot between two samples
        cannot clear a full margin at once. One profile for both planners
        (:meth:`~formation_planner.receding.RecedingPlanner.margin_profile`), each evaluating it at the
        times of the samples it constrains.
    recovery_tolerance : float
        A robot already closer than its body clearance to an obstacle (or another robot) must not get
        closer, up to this tolerance, m.
    goal_margin_release : float
        Two robots both closer than this to their goals, whose goals are closer than ``d_min`` plus
        both margins, keep only the margin their goals leave (``d_min`` stays hard), m.
    nominal_switch : float
        A robot whose replayed previous plan ends this much farther (geodesically) from its goal than
        a turn-and-go rollout along its shortest path takes the rollout as nominal, m.
    arrival_switch : float
        ... and so does a robot whose replayed plan ends farther than this from its goal while the
        rollout gets at least twice as close, m (a robot at rest near its goal, facing away).
    ref_speed_fraction : float
        Speed of the reference trajectory (seed C3) as a fraction of ``v_max``.
    reactive : ReactiveSettings
        The reactive mode (:mod:`formation_planner.reactive`): the plan taken when the optimiser has
        no verified answer in time, and the nominal when the previous plan no longer fits the robots.
    progress_window : float
        Liveness monitor: when over this time no robot got ``progress_min`` closer to its goal
        (geodesically) while some robot is short of it, the planner is stuck, s.
    progress_min : float
        See ``progress_window``, m.
    stuck_hold : float
        After a stuck verdict the reactive mode leads for this long (its plan is the nominal and, if
        the optimiser does not improve on its progress, the plan), with the priorities rotated, s.
    blocked_hold : float
        When robots given their turn-and-go rollouts (``nominal_switch``) leave the MILP's warm start
        unrepairable, the reactive mode leads for this long, s (the rollouts run into each other;
        another solve from the same nominals would fail the same way).
    prediction_margin_rate : float
        A moving obstacle is predicted at constant velocity; the clearance kept from it grows by this
        much per second of prediction (its velocity estimate is not exact), m/s.
    arrival_radius, arrival_tolerance, arrival_slack : float
        Arrival guard: a robot within ``arrival_radius`` of its goal whose solver plan ends farther from
        it than ``arrival_tolerance`` and than the turn-and-go rollout's end plus ``arrival_slack`` is
        given that rollout instead, when the joint plan still verifies (an optimiser in a local optimum
        can circle a goal for seconds), m.
    """

    dt: float = _f(0.1, gt=0.0, le=2.0)
    discretisation: str = field(default="euler", metadata={"choices": ("midpoint", "euler")})
    horizon: int = field(default=50, metadata={"ge": 2, "le": 400})
    time_limit: float = _f(0.065, gt=0.0)
    deterministic: bool = False
    safety_margin: float = _f(0.015, ge=0.0, le=0.5)
    hard_margin: float = _f(0.005, ge=0.0)
    margin_ramp: float = _f(0.6, ge=0.0)
    recovery_tolerance: float = _f(0.002, ge=0.0, le=0.05)
    goal_margin_release: float = _f(0.3, ge=0.0)
    nominal_switch: float = _f(0.3, ge=0.0)
    arrival_switch: float = _f(0.01, ge=0.0)
    ref_speed_fraction: float = _f(0.9, gt=0.0, le=1.0)
    reactive: ReactiveSettings = field(default_factory=ReactiveSettings)
    progress_window: float = _f(4.0, gt=0.0)
    progress_min: float = _f(0.05, gt=0.0)
    stuck_hold: float = _f(3.0, ge=0.0)
    blocked_hold: float = _f(1.0, ge=0.0)
    prediction_margin_rate: float = _f(0.03, ge=0.0, le=1.0)
    arrival_radius: float = _f(0.5, ge=0.0)
    arrival_tolerance: float = _f(0.02, gt=0.0)
    arrival_slack: float = _f(0.05, ge=0.0)

    def validate(self, where: str) -> None:
        if self.hard_margin > self.safety_margin:
            raise ScenarioError(
                f"{where}.hard_margin ({self.hard_margin} m) must not exceed "
                f"safety_margin ({self.safety_margin} m)"
            )


@dataclass(frozen=True)
class MilpSettings(RecedingSettings):
    """Receding-horizon MILP planner settings.

    The fields every receding-horizon planner shares are documented in :class:`RecedingSettings`; the
    MILP's defaults for them: ``dt`` 0.2 s, ``midpoint`` steps, ``horizon`` 14 (2.8 s), ``time_limit``
    65 ms, ``margin_ramp`` 0.6 s.

    Attributes
    ----------
    trust_region : float
        Half-width of the box around the nominal (previous) plan in which each planned position must
        stay, m. It gives tight big-M values and lets pruning drop disjunctions that cannot matter.
    trust_growth : float
        Factor applied to the trust region and the decision band after an infeasible attempt.
    trust_attempts : int
        Attempts per replan (each with a larger trust region) before falling back.
    heading_trust : float
        Largest difference between planned and nominal heading at any step, rad (keeps the unicycle
        linearisation accurate).
    decision_band : float
        Binaries are kept only for faces within this distance of the nominal; a face the nominal
        clears by more becomes a plain linear row, m.
    bevel_angle : float
        Obstacle corners sharper than this get bevel faces (tangent to the rounded inflated corner),
        rad; a box gets one bevel per corner at the default. Without bevels a robot can sit in the
        square pocket at an inflated corner, short of both faces.
    separation_faces : int
        Faces of the polygon that circumscribes the ``d_min`` disc for robot-robot separation.
    norm_faces : int
        Directions of the polygonal norm of the goal term (C1).
    aux_norm_faces : int
        Directions of the polygonal norms of the reference (C3) and leader (C4) terms.
    scp_iterations : int
        Re-linearisations of the dynamics around the answer (sequential convex programming) per
        replan; they keep the LP from exploiting the linearisation.
    scp_tolerance : float
        Model error at which re-linearising stops, m.
    aux_stride : int
        The reference (C3) and leader (C4) terms are summed over every ``aux_stride``-th step with
        their weights multiplied by it: a coarser quadrature of the same sums, fewer LP rows.
    improve : str
        How the warm-start LP is improved: ``local`` (dual-guided search over the binaries with
        hot-started LP re-solves), ``highs`` (HiGHS branch-and-cut) or ``none``.
    improve_time_limit : float
        Time the improvement may take, s (within ``time_limit``).
    improve_by : float
        The improvement stops once the replan has taken this long, s (whatever ``improve_time_limit``
        leaves): on a slow replan (a loaded machine, a large LP) it yields its time, which keeps the
        tail of the replan times down. The local search changes the executed paths very little (seed_4
        and the 4 x 3 grid: the same arrival times and path lengths to the centimetre without it).
    improve_max_solves : int
        LP solves the local search may make per replan; with it, replans are repeatable run to run
        unless the time limit binds first.
    warm_start : bool
        Fix the binaries to the nominal plan's choices and solve that LP first (False: straight to
        HiGHS branch-and-cut, the baseline).
    prune : bool
        Drop binaries (and whole disjunctions) that the trust region makes irrelevant.
    threads : int
        Solver threads.
    """

    # shared fields (RecedingSettings) with the MILP's own defaults
    dt: float = _f(0.2, gt=0.0, le=2.0)
    discretisation: str = field(default="midpoint", metadata={"choices": ("midpoint", "euler")})
    horizon: int = field(default=14, metadata={"ge": 2, "le": 200})
    time_limit: float = _f(0.065, gt=0.0)
    margin_ramp: float = _f(0.6, ge=0.0)
    # the MILP's own
    trust_region: float = _f(0.5, gt=0.0)
    trust_growth: float = _f(2.0, ge=1.0)
    trust_attempts: int = field(default=2, metadata={"ge": 1, "le": 10})
    heading_trust: float = _f(0.6, gt=0.0, le=3.2)
    decision_band: float = _f(0.06, ge=0.0)
    bevel_angle: float = _f(0.7854, gt=0.05, le=3.2)
    separation_faces: int = field(default=8, metadata={"ge": 4, "le": 32})
    norm_faces: int = field(default=8, metadata={"ge": 4, "le": 64})
    aux_norm_faces: int = field(default=4, metadata={"ge": 4, "le": 64})
    scp_iterations: int = field(default=2, metadata={"ge": 0, "le": 20})
    scp_tolerance: float = _f(0.003, gt=0.0)
    aux_stride: int = field(default=2, metadata={"ge": 1, "le": 10})
    improve: str = field(default="local", metadata={"choices": ("local", "highs", "none")})
    improve_time_limit: float = _f(0.025, gt=0.0)
    improve_by: float = _f(0.03, gt=0.0)
    improve_max_solves: int = field(default=5, metadata={"ge": 0, "le": 1000})
    warm_start: bool = True
    prune: bool = True
    threads: int = field(default=1, metadata={"ge": 1, "le": 64})

    def validate(self, where: str) -> None:
        super().validate(where)
        if self.improve_time_limit > self.time_limit:
            raise ScenarioError(
                f"{where}.improve_time_limit ({self.improve_time_limit} s) must not exceed "
                f"time_limit ({self.time_limit} s)"
            )


@dataclass(frozen=True)
class CcilqSettings(RecedingSettings):
    """Receding-horizon CCILQ game planner settings (seed §2; see :mod:`formation_planner.ccilq`).

    The fields every receding-horizon planner shares are documented in :class:`RecedingSettings`; the
    CCILQ planner's defaults for them: ``dt`` 0.1 s, ``euler`` steps (the seed's eq. 5; at dt 0.1 s the
    tracked closed loop stays within 1.5 mm of Euler plans on seed_4, while midpoint games took 18
    instead of 7 inner iterations to converge cold on the diamond scenarios), ``horizon`` 50 (5 s),
    ``time_limit`` 45 ms for a warm-started replan, ``margin_ramp`` 0.5 s, and ``hard_margin`` equal to
    ``safety_margin`` (15 mm): the game's chance constraints keep the whole margin (the soft penalty
    alone let the plans hug the obstacles at 2 mm, with the safety filter braking 60 % of the time).

    Attributes
    ----------
    cold_time_limit : float
        Budget of a cold solve (first replan, after a reset or a goal change), s.
    max_iterations : int
        Inner iLQ iterations of a cold solve, summed over the outer iterations.
    warm_iterations : int
        Inner iterations of a warm-started replan (the time limit may stop it sooner); a cap keeps
        replans repeatable from run to run.
    max_outer : int
        Augmented-Lagrangian outer iterations per solve.
    residual_tolerance : float
        Largest tightened chance-constraint (and arena) residual of a converged solve, m.
    step_tolerance : float
        The inner loop has converged when the largest input change of an accepted step is below
        this, in units of the limits (``|dv| / v_max`` and ``|domega| / omega_max``).
    cost_tolerance : float
        ... or when the merit falls by less than this fraction of its value (0.1 %: on the 4-robot
        formations the iterations after that changed the merit by less than 0.05 % in all and took
        half of a cold solve's time).
    al_penalty : float
        Initial augmented-Lagrangian penalty ``mu``, cost units per m^2.
    al_growth : float
        ``mu`` is multiplied by this after an outer iteration whose largest residual did not fall
        below ``al_decrease`` times the previous one.
    al_decrease : float
        Residual decrease that keeps ``mu`` unchanged (see ``al_growth``).
    al_penalty_max : float
        Upper bound of ``mu``.
    noise_position : float
        Standard deviation of the additive process noise of each position coordinate per step, m
        (``W = diag(sp^2, sp^2, sh^2)`` per robot, seed eq. 5).
    noise_heading : float
        Standard deviation of the additive heading noise per step, rad.
    epsilon : float
        Allowed probability of violating an obstacle constraint at a step (seed eq. 7).
    delta : float
        Allowed probability of violating a robot-robot separation at a step (seed eq. 8).
    covariance_model : str
        Which closed loop the chance constraints' covariances describe: ``driver`` (default) the
        robots as they run, the driver's tracking law (``tracking``, at ``driver_rate_hz``) following
        the plan (:func:`formation_planner.tracking_covariance.tracking_covariance`); ``game`` the
        game's own feedback policy ``u = -K x + g`` (seed eq. 9), which no robot executes.
    driver_rate_hz : float
        Control rate of the drivers that execute the plans (their ``control_rate_hz``), Hz.
    tracking : TrackingGains
        Gains of the drivers' tracking law (their ``gains``; ``config/ros/driver.yaml``).
    soft_weight : float
        Penalty on the part of a margin that the current poses do not allow as a hard constraint,
        per m^2 per step (a robot pushed into a margin by noise is pushed back out).
    guide_margin : float
        Extra inflation of the shortest-path guidance over the planning clearance, m: room for the
        chance-constraint tightening so that the guidance's waypoints are reachable.
    heading_trust : float
        Largest heading change of one inner step at any sample, rad (linearisation trust region).
    position_trust : float
        Largest position change of one inner step at any sample, m.
    trust_min : float
        The trust region (both of the above) is halved after a short step and doubled after a full
        one, between this fraction and 1.
    damping : float
        Initial Levenberg–Marquardt damping of each player's state update, cost units per m^2 (or
        rad^2) per step: it makes up for the dynamics' curvature that Gauss–Newton leaves out.
    damping_factor : float
        The damping is divided by this after a full step and multiplied by it after a short one.
    damping_min, damping_max : float
        Range of the damping.
    line_search : tuple of float
        Step lengths tried on each inner step, largest first, evaluated in one batched rollout.
    priority_hysteresis : float
        Robots swap priority ranks (who yields to whom, see the planner's notes) only when their
        progress along the direction of travel differs by more than this, m.
    interior_offset : float
        The game's Lagrangian terms aim this far inside the chance constraints that the QP enforces,
        m, so that once the multipliers are right the game's step needs no correction.
    input_backoff : float
        The game clamps its input steps this fraction of the input range inside the limits (the QP and
        the rollout keep the true limits), for the same reason.
    slack_weight : float
        Linear penalty of the QP's per-constraint-group slack (keeps the QP feasible; any slack used
        is reported as a residual), per m.
    violation_weight : float
        Weight of the hard-constraint violations (sum over constraint groups of the largest violation)
        in the line-search merit, per m: large, so that a step that restores feasibility is taken.
    slack_quadratic : float
        Quadratic penalty of the same slacks, per m^2 (with a moderate linear weight it keeps OSQP's
        relative tolerances meaningful while making any slack tiny).
    qp_feedback_weights : tuple of 2 floats
        Heading and input weights, relative to a unit position weight, of the stiff LQR feedback whose
        deviations are the QPs' input variables (a change of variables that keeps OSQP fast; any
        stabilising feedback gives the same QP solution), rad^-2 and (m/s)^-2 per m^-2.
    qp_feedback_min_speed : float
        That feedback is computed at no less than this speed (lateral control needs motion), m/s.
    reserve_fraction : float
        Fraction of each replan's budget kept back from the solver for verification and packaging.
    osqp_eps_abs, osqp_eps_rel : float
        Absolute and relative tolerances of OSQP (the QP gives a search direction; the chance
        constraints are judged on the nonlinear rollout).
    osqp_max_iter : int
        ADMM iterations per OSQP solve.
    osqp_rho : float
        Initial ADMM step of OSQP.
    """

    # shared fields (RecedingSettings) with the CCILQ planner's own defaults
    dt: float = _f(0.1, gt=0.0, le=1.0)
    discretisation: str = field(default="euler", metadata={"choices": ("euler", "midpoint")})
    horizon: int = field(default=50, metadata={"ge": 2, "le": 400})
    time_limit: float = _f(0.045, gt=0.0)
    hard_margin: float = _f(0.015, ge=0.0)
    margin_ramp: float = _f(0.5, ge=0.0)
    # the CCILQ planner's own
    cold_time_limit: float = _f(1.0, gt=0.0)
    max_iterations: int = field(default=80, metadata={"ge": 1, "le": 10000})
    warm_iterations: int = field(default=6, metadata={"ge": 1, "le": 10000})
    max_outer: int = field(default=6, metadata={"ge": 1, "le": 100})
    residual_tolerance: float = _f(1e-3, gt=0.0)
    step_tolerance: float = _f(5e-3, gt=0.0)
    cost_tolerance: float = _f(1e-3, ge=0.0)
    al_penalty: float = _f(10.0, gt=0.0)
    al_growth: float = _f(10.0, ge=1.0)
    al_decrease: float = _f(0.25, gt=0.0, le=1.0)
    al_penalty_max: float = _f(1e6, gt=0.0)
    noise_position: float = _f(0.001, ge=0.0, le=0.1)
    noise_heading: float = _f(0.002, ge=0.0, le=1.0)
    epsilon: float = _f(0.05, gt=0.0, lt=0.5)
    delta: float = _f(0.05, gt=0.0, lt=0.5)
    covariance_model: str = field(default="driver", metadata={"choices": ("driver", "game")})
    driver_rate_hz: float = _f(20.0, gt=0.0, le=1000.0)
    tracking: TrackingGains = field(default_factory=TrackingGains)
    soft_weight: float = _f(200.0, ge=0.0)
    guide_margin: float = _f(0.015, ge=0.0, le=0.5)
    heading_trust: float = _f(0.3, gt=0.0, le=3.2)
    position_trust: float = _f(0.3, gt=0.0)
    trust_min: float = _f(0.05, gt=0.0, le=1.0)
    damping: float = _f(0.01, ge=0.0)
    damping_factor: float = _f(4.0, ge=1.0)
    damping_min: float = _f(1e-4, ge=0.0)
    damping_max: float = _f(100.0, gt=0.0)
    line_search: tuple[float, ...] = field(default=(1.0, 0.5, 0.25, 0.1), metadata={"gt": 0.0, "le": 1.0})
    priority_hysteresis: float = _f(0.3, ge=0.0)
    interior_offset: float = _f(0.001, ge=0.0, le=0.05)
    input_backoff: float = _f(0.005, ge=0.0, le=0.1)
    slack_weight: float = _f(100.0, gt=0.0)
    slack_quadratic: float = _f(1e6, gt=0.0)
    violation_weight: float = _f(1e4, gt=0.0)
    qp_feedback_weights: tuple[float, float] = field(default=(0.01, 0.01), metadata={"gt": 0.0})
    qp_feedback_min_speed: float = _f(0.05, gt=0.0)
    reserve_fraction: float = _f(0.1, ge=0.0, lt=1.0)
    osqp_eps_abs: float = _f(1e-4, gt=0.0)
    osqp_eps_rel: float = _f(1e-3, gt=0.0)
    osqp_max_iter: int = field(default=400, metadata={"ge": 10, "le": 100000})
    osqp_rho: float = _f(0.1, gt=0.0)

    def validate(self, where: str) -> None:
        super().validate(where)
        if self.time_limit > self.cold_time_limit:
            raise ScenarioError(
                f"{where}.time_limit ({self.time_limit} s) must not exceed "
                f"cold_time_limit ({self.cold_time_limit} s)"
            )
        if not self.line_search:
            raise ScenarioError(f"{where}.line_search must list at least one step length, got []")
        if list(self.line_search) != sorted(self.line_search, reverse=True):
            raise ScenarioError(f"{where}.line_search must be decreasing, got {list(self.line_search)}")
        if self.warm_iterations > self.max_iterations:
            raise ScenarioError(
                f"{where}.warm_iterations ({self.warm_iterations}) must not exceed max_iterations "
                f"({self.max_iterations})"
            )


@dataclass(frozen=True)
class PlannerSettings:
    """Which planner runs and the settings of each kind (``planner:`` in a scenario)."""

    kind: PlannerKind = PlannerKind.MILP
    milp: MilpSettings = field(default_factory=MilpSettings)
    ccilq: CcilqSettings = field(default_factory=CcilqSettings)


@dataclass(frozen=True)
class SimSettings:
    """Closed-loop simulator settings (``sim:`` in a scenario).

    Attributes
    ----------
    replan_period : float
        Time between replans, s (the control period of the planner).
    step : float
        Integration step of the robot model, s.
    sample_period : float
        Period of the recorded trajectory samples, s.
    t_max : float or None
        Time limit of the run, s; None derives one from the path lengths.
    goal_tolerance : float
        A robot counts as arrived when it is this close to its goal, m.
    process_noise : float
        Standard deviation of the position noise added per second of motion, m / sqrt(s).
    process_noise_heading : float
        Standard deviation of the heading noise added per second of motion, rad / sqrt(s) (the
        planner's ``noise_heading`` per plan step ``dt`` is ``process_noise_heading sqrt(dt)``).
    process_noise_at_rest : bool
        Add the process noise to robots that stand still too (as the planners' noise model, seed
        eq. 5, does); by default only a moving robot drifts.
    pose_noise : float
        Standard deviation of the measured position noise, m (heading noise is this divided by 0.1 m).
    seed : int
        Seed of the noise generator.
    barrier : BarrierSettings
        The control-barrier safety filter every simulated robot runs on its commands, as a driver does
        (:mod:`jetbot_driver.barrier`): on the measured poses of every robot, with the others'
        velocities estimated from their measured positions over ``velocity_window``.
    velocity_window : float
        Span of the measured positions of the velocity estimates, s.
    """

    replan_period: float = _f(0.1, gt=0.0)
    step: float = _f(0.01, gt=0.0)
    sample_period: float = _f(0.02, gt=0.0)
    t_max: float | None = None
    goal_tolerance: float = _f(0.02, gt=0.0)
    process_noise: float = _f(0.0, ge=0.0)
    process_noise_heading: float = _f(0.0, ge=0.0)
    process_noise_at_rest: bool = False
    pose_noise: float = _f(0.0, ge=0.0)
    seed: int = 0
    barrier: BarrierSettings = field(default_factory=BarrierSettings)
    velocity_window: float = _f(0.3, gt=0.0, le=5.0)

    def validate(self, where: str) -> None:
        if self.step > self.replan_period:
            raise ScenarioError(
                f"{where}.step ({self.step} s) must not exceed replan_period ({self.replan_period} s)"
            )
        if self.t_max is not None and not self.t_max > 0:
            raise ScenarioError(f"{where}.t_max must be > 0 s, got {self.t_max}")
