"""Typed settings of the base-station nodes (defaults here; ROS parameters override them).

Each node declares one ROS parameter per field (:func:`formation_msgs_py.runtime.declare_settings`);
``config/ros/planner.yaml`` and ``config/ros/sim.yaml`` list them with their defaults. Values are checked
by :func:`formation_planner.config.from_mapping` (errors name the parameter and the value).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from formation_msgs_py.goal import DEFAULT_SPACING_M, SHAPES
from jetbot_driver.motor_settings import CMD_TIMEOUT_META, MotorsNodeSettings

from ..exceptions import ScenarioError
from .tracking import UncontrolledSettings

#: The repository root (for config paths given relative to it, e.g. ``config/scenarios/seed_4.yaml``).
REPO_ROOT = Path(__file__).resolve().parents[3]
#: Default scenario: the seed's lab (arena, obstacles, three JetBots).
DEFAULT_SCENARIO = "config/scenarios/seed_4.yaml"


def resolve_config_path(value: str, key: str) -> Path:
    """``value`` as an existing file: absolute, relative to the working directory, or to the repository.

    Raises
    ------
    ScenarioError
        Naming ``key`` and the value when no such file exists.
    """
    p = Path(value).expanduser()
    for cand in (p, Path.cwd() / p, REPO_ROOT / p) if not p.is_absolute() else (p,):
        if cand.is_file():
            return cand.resolve()
    raise ScenarioError(f"{key}: no file {value!r} (looked in {Path.cwd()} and {REPO_ROOT})")


@dataclass(frozen=True)
class GoalPoseSettings:
    """How a goal pose on ``/formation/goal_pose`` becomes a goal (:mod:`formation_msgs_py.goal_pose`).

    Attributes
    ----------
    shape : str
        The shape placed at the pose (``V`` works for any number of robots).
    spacing_m : float
        Distance between neighbouring slots, m.
    leader : str
        Formation leader (``auto``: the one in force).
    """

    shape: str = field(default="V", metadata={"choices": SHAPES})
    spacing_m: float = field(default=DEFAULT_SPACING_M, metadata={"gt": 0.0, "le": 10.0})
    leader: str = "auto"


@dataclass(frozen=True)
class PlannerNodeSettings:
    """Parameters of ``formation-planner``.

    Attributes
    ----------
    scenario_file : str
        Arena, obstacles, robots (ids, radii), limits, d_min and planner settings.
    planner : str
        ``milp``, ``ccilq`` or ``scenario`` (the scenario's ``planner.kind``).
    replan_rate_hz : float
        Replans per second (the solve runs on a worker thread, never in a callback), Hz.
    pose_timeout_s : float
        A robot whose newest pose is older than this is stale: an obstacle at its last position, and
        every other robot holds, s.
    goal_tolerance_m : float
        Every robot this close to its goal: ``goal_reached``, the robots hold there, m.
    goal_hysteresis : float
        Planning resumes when a robot drifts farther than ``goal_tolerance_m`` times this.
    hold_lead_s : float
        A robot told to hold stops where its current plan puts it this far ahead (the time a plan takes
        to reach the driver), so that it does not turn back for the distance it travels meanwhile, s.
    markers_period_s : float
        Period of ``/formation/markers``, s.
    use_scenario_goals : bool
        Start with the scenario file's goals in force (default: wait for a goal on ``/formation/goal``).
    safety_margin_m : float
        ``safety_margin`` override of the planner that runs, m (negative: the scenario's).
    time_limit_s : float
        ``time_limit`` override per replan of the planner that runs, s (zero or negative: the
        scenario's).
    deadline_s : float
        Hard deadline of a replan, s: the optimiser runs in a worker process and, when its answer is not
        there by then, the reactive mode's plan (computed meanwhile in the node) goes out instead
        (:mod:`formation_planner.deadline`; the status counts ``deadline_miss``). Zero: solve in the
        node's replan thread, bounded by the solver's own ``time_limit`` only.
    goal_state_file : str
        Where the last accepted goal is kept, so that a restarted planner resumes it: ``auto``
        (``$XDG_STATE_HOME/formation-stack/planner_goal_domain<ROS_DOMAIN_ID>.json``, by default under
        ``~/.local/state``), a path, or empty (not kept).
    restore_goal : bool
        On start, resume the goal of ``goal_state_file`` (the status says ``goal.source: state file``).
    restore_goal_max_age_s : float
        Resume it only if the planner that kept it had it in force at most this long ago (it rewrites the
        file every ``goal_state_period_s`` while a goal is in force), s: a restart resumes, a new session
        the next day does not.
    goal_state_period_s : float
        Period of the rewrites of ``goal_state_file`` while a goal is in force, s.
    diagnostics_period_s : float
        Period of the planner's report on ``/diagnostics``, s.
    fallback_warn_fraction : float
        The diagnostics warn when more than this fraction of the recent replans fell back.
    uncontrolled : UncontrolledSettings
        When a robot counts as not following its plan (:mod:`formation_planner.ros.tracking`).
    goal_pose : GoalPoseSettings
        The formation a goal pose places (the last accepted JSON ``shape`` goal sets it).
    """

    scenario_file: str = DEFAULT_SCENARIO
    planner: str = field(default="scenario", metadata={"choices": ("scenario", "milp", "ccilq")})
    replan_rate_hz: float = field(default=10.0, metadata={"gt": 0.0, "le": 100.0})
    pose_timeout_s: float = field(default=0.5, metadata={"gt": 0.0})
    goal_tolerance_m: float = field(default=0.03, metadata={"gt": 0.0})
    goal_hysteresis: float = field(default=2.0, metadata={"ge": 1.0})
    hold_lead_s: float = field(default=0.1, metadata={"ge": 0.0, "le": 2.0})
    markers_period_s: float = field(default=0.5, metadata={"gt": 0.0})
    use_scenario_goals: bool = False
    safety_margin_m: float = -1.0
    time_limit_s: float = 0.0
    deadline_s: float = field(default=0.08, metadata={"ge": 0.0, "le": 10.0})
    goal_state_file: str = "auto"
    restore_goal: bool = True
    restore_goal_max_age_s: float = field(default=600.0, metadata={"gt": 0.0})
    goal_state_period_s: float = field(default=5.0, metadata={"gt": 0.0})
    diagnostics_period_s: float = field(default=1.0, metadata={"gt": 0.0})
    fallback_warn_fraction: float = field(default=0.25, metadata={"ge": 0.0, "le": 1.0})
    uncontrolled: UncontrolledSettings = field(default_factory=UncontrolledSettings)
    goal_pose: GoalPoseSettings = field(default_factory=GoalPoseSettings)


@dataclass(frozen=True)
class SimNodeSettings:
    """Parameters of ``formation-sim-node`` (simulated JetBots).

    Attributes
    ----------
    scenario_file : str
        Robots (ids, start poses) and arena.
    robots : tuple of str
        Robots to simulate (empty: every robot of the scenario).
    rate_hz : float
        Pose rate (the camera's frame rate), Hz; the robots are integrated exactly between ticks.
    pose_noise_m : float
        Standard deviation of the measured position noise, m.
    heading_noise_rad : float
        Standard deviation of the measured heading noise, rad.
    process_noise : float
        Position noise of the motion while a robot moves, m / sqrt(s).
    slip : float
        Fraction of the commanded speeds lost (wheel slip): the robot moves at ``(1 - slip)`` of ``v``
        and ``omega``.
    cmd_latency_s : float
        Time between a ``cmd_vel`` arriving and the wheels following it, s.
    cmd_timeout_s : float
        A robot whose last command arrived this long ago stops (and stays stopped until the next
        command), s: the simulated JetBots behave as real ones running ``jetbot-motors``, whose
        parameter of the same name and default (0.25 s) this is
        (:class:`jetbot_driver.motor_settings.MotorsNodeSettings`). ``/formation/estop`` stops them too.
    pose_latency_s : float
        Time between a pose's capture (its stamp) and its publication (a tracker's processing), s.
    seed : int
        Seed of the noise.
    publish_pose : bool
        Publish ``/<id>/pose`` directly (false: poses come from a tracker rendering ``ground_truth``).
    publish_ground_truth : bool
        Publish the true pose on ``/<id>/ground_truth``.
    cmd_vel_stamped : bool
        Subscribe to ``TwistStamped`` commands instead of ``Twist``.
    obstacle_rate_hz : float
        How often the scenario's moving and appearing obstacles are published on
        ``/formation/obstacles`` (the node plays the camera for them), Hz; 0: not at all.
    obstacle_clock : str
        When the scenario's clock (``velocity``, ``appears``, ``disappears``) starts: ``first_motion``
        (the first non-zero command, as ``formation-sim``'s t = 0 is the first replan) or ``start``
        (the node's start). Until then they stand where they are at t = 0.
    """

    scenario_file: str = DEFAULT_SCENARIO
    robots: tuple[str, ...] = ()
    rate_hz: float = field(default=30.0, metadata={"gt": 0.0, "le": 1000.0})
    pose_noise_m: float = field(default=0.0, metadata={"ge": 0.0})
    heading_noise_rad: float = field(default=0.0, metadata={"ge": 0.0})
    process_noise: float = field(default=0.0, metadata={"ge": 0.0})
    slip: float = field(default=0.0, metadata={"ge": 0.0, "lt": 1.0})
    cmd_latency_s: float = field(default=0.0, metadata={"ge": 0.0, "le": 5.0})
    cmd_timeout_s: float = field(default=MotorsNodeSettings.cmd_timeout_s, metadata=CMD_TIMEOUT_META)
    pose_latency_s: float = field(default=0.0, metadata={"ge": 0.0, "le": 5.0})
    seed: int = 0
    publish_pose: bool = True
    publish_ground_truth: bool = True
    cmd_vel_stamped: bool = False
    obstacle_rate_hz: float = field(default=10.0, metadata={"ge": 0.0, "le": 100.0})
    obstacle_clock: str = field(default="first_motion", metadata={"choices": ("first_motion", "start")})
