"""``formation-planner``: the formation planner as a ROS 2 node on the base station.

Usage::

    formation-planner
    formation-planner --ros-args --params-file config/ros/planner.yaml
    formation-planner --ros-args -p scenario_file:=config/scenarios/seed_4.yaml -p planner:=milp

Topics (relative names, so ``-r __ns:=/lab`` moves them all; types and QoS in
:mod:`formation_msgs_py.names`):

=========================  ===============================  ===========================================
topic                      type                             direction
=========================  ===============================  ===========================================
``<id>/pose``              geometry_msgs/PoseStamped        subscribed, every robot of the scenario
``formation/goal``         std_msgs/String (JSON)           subscribed (:mod:`formation_msgs_py.goal`),
                                                            transient local
``formation/goal_pose``    geometry_msgs/PoseStamped        subscribed (:mod:`formation_msgs_py.goal_pose`:
                                                            the ``goal_pose.*`` shape placed at the pose),
                                                            best effort (matches RViz and Foxglove)
``/formation/estop``       std_msgs/Bool                    subscribed (absolute: one stop for all),
                                                            transient local
``formation/obstacles``    visualization_msgs/MarkerArray   subscribed: obstacles added, moved, removed
                                                            at run time (:mod:`formation_msgs_py.obstacles`)
``<id>/plan``              nav_msgs/Path                    published per replan (or hold)
``formation/status``       std_msgs/String (JSON)           published every tick
                                                            (:mod:`formation_msgs_py.status`)
``formation/markers``      visualization_msgs/MarkerArray   published every ``markers_period_s``
``/diagnostics``           diagnostic_msgs/DiagnosticArray  published every ``diagnostics_period_s``
=========================  ===============================  ===========================================

Threads: pose and goal callbacks (a single-threaded executor) only store data: a pose under a short
lock, a goal message (its serialised bytes: the subscription is raw) in a newest-wins inbox
(:class:`formation_planner.ros.goals.GoalInbox`, queue depth ``names.GOAL_SUBSCRIPTION_DEPTH``). A goal
thread checks the newest goal outside the lock (bounded parsing, validation against the scenario: up to
~15 ms for a hostile 64 KiB text) and only hands the result over under it; a goal replaced by a newer
one before it was checked is counted in ``goals_dropped``, and nothing a goal message holds can stop the
node (the reason goes to ``last_rejection``). The replans run on a worker thread at ``replan_rate_hz``,
so a 20-80 ms solve (or one cut at the planner's time limit) never delays a callback. Decisions
(waiting, holding for stale robots, goal reached) are made by the pure
:class:`formation_planner.ros.supervisor.Supervisor`; its docstring explains how ``t0`` is chosen (the
newest pose stamp) and how latency is absorbed by the drivers.

Obstacles: the scenario file's static obstacles, plus the live ones of ``formation/obstacles`` (the
tracker's people, the simulator's moving obstacles, ``formation-obstacle``). The callback converts and
checks the message (:func:`formation_msgs_py.convert.obstacles_from_msg`, microseconds per marker) and
stores it under the lock; the replan thread gives the planner the new world (``set_world``) when it
changed, so it is used from the next replan. A refused marker's reason is in the status
(``world.last_rejection``); robots that an obstacle arrived on are in ``world.overlapping``. The file's
moving and appearing obstacles are not used here (their clock is the simulator's: ``formation-sim-node``
publishes them).

E-stop: ``/formation/estop`` true puts the planner in ``estopped``: it holds every robot where it is and
replans nothing until a false (the drivers and motors nodes stop on their own, the planner only keeps
its plans from driving them on afterwards).

Stopping (SIGINT, SIGTERM): the node first sends every robot a stop plan (one pose at its measured
position, already due: each driver commands zero at its next control tick), then stops its worker;
nothing is published after the stop plan.

Restarting: the last accepted goal is kept in ``goal_state_file`` (rewritten every
``goal_state_period_s`` while it is in force); a planner started with ``restore_goal`` (the default)
resumes it when it was in force at most ``restore_goal_max_age_s`` ago (``goal.source`` is then
``state file`` in the status; a goal not restored is reported in ``last_rejection``).

Entry point: :func:`main`.
"""

from __future__ import annotations

import dataclasses
import functools
import sys
import threading
import time
import traceback
from collections import deque
from typing import Any

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter

from formation_msgs_py import names
from formation_msgs_py.convert import (
    ConversionError,
    diagnostics_to_msg,
    markers_to_msg,
    obstacles_from_msg,
    plan_to_paths,
    pose_from_msg,
    stamp_to_ns,
    string_msg,
    t0_ns_on_grid,
)
from formation_msgs_py.goal import GoalError
from formation_msgs_py.goal_pose import goal_from_pose
from formation_msgs_py.qos import profile
from formation_msgs_py.runtime import declare_settings
from formation_msgs_py.world import WorldInfo, world_to_json

from ..deadline import DeadlinePlanner
from ..exceptions import FormationError
from ..planner import Planner, make_planner
from ..scenario import Scenario, load_scenario
from ..world import World
from .goal_state import GoalStateError, goal_state_path, load_goal_state, save_goal_state
from .settings import PlannerNodeSettings, resolve_config_path
from .supervisor import Action, PoseSample, Supervisor, Tick, check_goal

PROG = "formation-planner"


def planner_overrides(block: Any, settings: PlannerNodeSettings, kind: str) -> Any:
    """``block`` (the scenario's ``planner.<kind>`` settings) with the node's ``safety_margin_m`` and
    ``time_limit_s`` overrides applied and validated (raises ScenarioError naming the values)."""
    over: dict[str, float] = {}
    if settings.safety_margin_m >= 0:
        over["safety_margin"] = settings.safety_margin_m
        over["hard_margin"] = min(block.hard_margin, settings.safety_margin_m)
    if settings.time_limit_s > 0:
        over["time_limit"] = settings.time_limit_s
        if hasattr(block, "improve_time_limit"):
            over["improve_time_limit"] = min(block.improve_time_limit, settings.time_limit_s)
        if hasattr(block, "cold_time_limit"):
            over["cold_time_limit"] = max(block.cold_time_limit, settings.time_limit_s)
    if not over:
        return block
    new = dataclasses.replace(block, **over)
    new.validate(f"planner.{kind} (ROS parameter overrides)")
    return new


def configured_scenario(settings: PlannerNodeSettings) -> Scenario:
    """The scenario file of ``settings`` with the overrides applied to the planner that runs."""
    scen = load_scenario(resolve_config_path(settings.scenario_file, "scenario_file"))
    kind = scen.planner.kind.value if settings.planner == "scenario" else settings.planner
    block = getattr(scen.planner, kind)
    new = planner_overrides(block, settings, kind)
    if new is not block:
        scen = dataclasses.replace(scen, planner=dataclasses.replace(scen.planner, **{kind: new}))
    return scen


#: Parameters that may be set while the planner runs (``formation-param set``); every other one is
#: read-only (the scenario, the planner kind, the margin it plans with, the state file, the periods of
#: its timers). Time limits and the deadline apply from the next replan (to the planner and to its
#: deadline worker process), the rest from the next tick; ``deadline_s`` may not switch between 0
#: (no worker) and a positive deadline while running.
LIVE_PARAMETERS = (
    "replan_rate_hz",
    "pose_timeout_s",
    "goal_tolerance_m",
    "goal_hysteresis",
    "hold_lead_s",
    "markers_period_s",
    "time_limit_s",
    "deadline_s",
    "goal_state_period_s",
    "fallback_warn_fraction",
    "uncontrolled",
    "goal_pose",
)


def world_info(scenario: Scenario, world: World) -> WorldInfo:
    """The ``/formation/world`` content for ``scenario``'s robots and arena and ``world``'s obstacles."""
    a = scenario.arena
    return WorldInfo(
        t_ref=world.t_ref,
        arena=(a.x_min, a.x_max, a.y_min, a.y_max),
        d_min=scenario.d_min,
        robots={r.id: r.radius for r in scenario.robots},
        obstacles=tuple(
            (n, tuple((float(x), float(y)) for x, y in p.vertices), (float(v[0]), float(v[1])))
            for n, p, v in zip(world.names, world.polygons, world.velocities, strict=True)
        ),
    )


class PlannerNode(Node):
    """Formation planner node (see the module docstring).

    Parameters
    ----------
    namespace : str
        Node namespace.
    parameter_overrides : list of rclpy Parameter, optional
        Parameter values (tests); otherwise ``--ros-args -p`` / ``--params-file``.
    """

    def __init__(
        self, namespace: str = "", parameter_overrides: list[Parameter] | None = None, **kwargs: Any
    ) -> None:
        super().__init__(
            names.PLANNER_NODE, namespace=namespace, parameter_overrides=parameter_overrides, **kwargs
        )
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path
        from std_msgs.msg import Bool, String
        from visualization_msgs.msg import MarkerArray

        self._lock = threading.Lock()
        self._planner_update: tuple[Any, float] | None = None  # (planner settings, deadline) to apply
        self.settings: PlannerNodeSettings = declare_settings(
            self,
            PlannerNodeSettings,
            "formation_planner",
            live=LIVE_PARAMETERS,
            apply=self._apply_settings,
            check=self._check_settings,
        )
        s = self.settings
        scen = configured_scenario(s)
        self._file_scenario = load_scenario(resolve_config_path(s.scenario_file, "scenario_file"))
        kind = None if s.planner == "scenario" else s.planner
        self.planner: Planner = (
            DeadlinePlanner(scen, kind, deadline=s.deadline_s)
            if s.deadline_s > 0
            else make_planner(scen, kind)
        )
        self.scenario = scen
        kind_settings = getattr(scen.planner, self.planner.kind.value, scen.planner.milp)
        horizon = int(getattr(kind_settings, "horizon", scen.planner.milp.horizon))
        self.supervisor = Supervisor(scen, s, self.planner.kind.value, self.planner.dt, horizon)
        self._stop = threading.Event()
        self._pub_lock = threading.Lock()  # plans are published under it; nothing after the stop plan
        self._closing = False
        # (t0 s, t0 ns) of the latest exactly stamped plans, newest last: a fallback is cut from one
        self._grids: deque[tuple[float, int]] = deque(maxlen=32)
        self._plan_pubs = {
            rid: self.create_publisher(Path, names.relative(names.plan_topic(rid)), profile(names.PLAN_QOS))
            for rid in scen.ids
        }
        self._status_pub = self.create_publisher(
            String, names.relative(names.STATUS_TOPIC), profile(names.STATUS_QOS)
        )
        self._world_pub = self.create_publisher(
            String, names.relative(names.WORLD_TOPIC), profile(names.WORLD_QOS)
        )
        self.publish_world(scen.static_world())
        self._markers_pub = self.create_publisher(
            MarkerArray, names.relative(names.MARKERS_TOPIC), profile(names.MARKERS_QOS)
        )
        pose_qos = profile(names.subscription_qos(names.POSE_QOS))
        for rid in scen.ids:
            self.create_subscription(
                PoseStamped,
                names.relative(names.pose_topic(rid)),
                functools.partial(self._on_pose, rid),
                pose_qos,
            )
        goal_qos = dataclasses.replace(
            names.subscription_qos(names.GOAL_QOS), depth=names.GOAL_SUBSCRIPTION_DEPTH
        )
        self.create_subscription(
            PoseStamped,
            names.relative(names.GOAL_POSE_TOPIC),
            self._on_goal_pose,
            profile(names.GOAL_POSE_SUBSCRIPTION_QOS),
        )
        self.create_subscription(
            String, names.relative(names.GOAL_TOPIC), self._on_goal, profile(goal_qos), raw=True
        )
        self._goal_thread = threading.Thread(
            target=self._goal_loop, name="formation_planner_goals", daemon=True
        )
        self._goal_thread.start()
        self.create_subscription(
            Bool, names.ESTOP_TOPIC, self._on_estop, profile(names.subscription_qos(names.ESTOP_QOS))
        )
        obstacle_qos = dataclasses.replace(
            names.subscription_qos(names.OBSTACLES_QOS), depth=names.OBSTACLES_SUBSCRIPTION_DEPTH
        )
        self.create_subscription(
            MarkerArray, names.relative(names.OBSTACLES_TOPIC), self._on_obstacles, profile(obstacle_qos)
        )
        self._diag_pub = self.create_publisher(
            DiagnosticArray, names.DIAGNOSTICS_TOPIC, profile(names.DIAGNOSTICS_QOS)
        )
        self.create_timer(s.diagnostics_period_s, self._publish_diagnostics)
        self._last_markers = -1e18
        self._uncontrolled: tuple[str, ...] = ()
        self._state_path = goal_state_path(s.goal_state_file)
        self._last_saved = -1e18
        self._restore()
        self._worker = threading.Thread(target=self._run, name="formation_planner_replan", daemon=True)
        self._worker.start()
        if self.supervisor.world.skipped_from_file:
            self.get_logger().info(
                f"{self.supervisor.world.skipped_from_file} obstacle(s) of {scen.name} move, appear or "
                f"disappear: they are taken from {names.OBSTACLES_TOPIC} (formation-sim-node publishes "
                "them), not from the file"
            )
        goals = (
            "goals from the scenario file"
            if s.use_scenario_goals
            else "waiting for a goal on /formation/goal"
        )
        self.get_logger().info(
            f"planning {list(scen.ids)} in scenario {scen.name} with {self.planner.kind.value} at "
            f"{s.replan_rate_hz:g} Hz; {goals}"
        )

    def now_s(self) -> float:
        return float(self.get_clock().now().nanoseconds) * 1e-9

    # -- live parameters (formation_msgs_py.runtime.declare_settings) ---------------------------------

    def _planner_block(self, settings: PlannerNodeSettings) -> Any:
        """The running planner's settings under ``settings``' overrides (raises ScenarioError)."""
        kind = self.planner.kind.value
        return planner_overrides(getattr(self._file_scenario.planner, kind), settings, kind)

    def _check_settings(self, settings: PlannerNodeSettings, changed: Any) -> str | None:
        leader = settings.goal_pose.leader
        if leader != "auto" and leader not in self.scenario.ids:
            return (
                f"goal_pose.leader {leader!r} is not a robot; robots are {list(self.scenario.ids)} (or auto)"
            )
        if "deadline_s" in changed and (settings.deadline_s > 0) != (self.settings.deadline_s > 0):
            return (
                f"deadline_s cannot switch between 0 (solve in the node) and a positive deadline (a "
                f"worker process) while the planner runs (now {self.settings.deadline_s:g} s): restart it"
            )
        try:
            self._planner_block(settings)
        except (FormationError, ValueError) as ex:
            return str(ex)
        return None

    def _apply_settings(self, settings: PlannerNodeSettings, changed: Any) -> None:
        """A live change (validated): the supervisor's from its next tick, the planner's (time limits,
        deadline) from its next replan, in the replan thread (:meth:`_replan_once`)."""
        block = self._planner_block(settings)
        with self._lock:
            self.settings = settings
            self.supervisor.settings = settings
            self.supervisor.monitor.settings = settings.uncontrolled
            self._planner_update = (block, settings.deadline_s)

    def _take_planner_update(self) -> None:
        """In the replan thread, before the planner is used: apply a live change of its settings."""
        with self._lock:
            update, self._planner_update = self._planner_update, None
        if update is None:
            return
        block, deadline = update
        set_settings = getattr(self.planner, "set_settings", None)
        if callable(set_settings):
            set_settings(block)
        if isinstance(self.planner, DeadlinePlanner) and deadline > 0:
            self.planner.deadline = deadline

    # -- callbacks (never wait for a solve) -----------------------------------------------------------

    def _on_pose(self, robot_id: str, msg: Any) -> None:
        try:
            x, y, th, stamp = pose_from_msg(msg)
        except ConversionError as ex:
            self.get_logger().warning(f"ignoring pose of {robot_id}: {ex}", throttle_duration_sec=5.0)
            return
        now = self.now_s()
        ns = stamp_to_ns(msg.header.stamp)
        sample = PoseSample(x, y, th, stamp, now, ns) if ns > 0 else PoseSample(x, y, th, now, now)
        with self._lock:
            self.supervisor.on_pose(robot_id, sample)

    def _on_estop(self, msg: Any) -> None:
        engaged = bool(msg.data)
        with self._lock:
            changed = self.supervisor.on_estop(engaged, self.now_s())
        if changed and engaged:
            self.get_logger().warning("e-stop engaged: every robot holds in place until a release")
        elif changed:
            self.get_logger().info("e-stop released: replanning from the measured poses")

    def _on_goal(self, data: bytes) -> None:
        """Store the goal message (serialised bytes) for the goal thread: O(1), no lock of the loop."""
        self.supervisor.inbox.put(data, self.now_s())

    def _goal_loop(self) -> None:
        """Check the newest goal outside the lock; hand it over under the lock (newest wins)."""
        while not self._stop.is_set():
            entry = self.supervisor.inbox.take(timeout=0.2)
            if entry is None:
                continue
            try:
                result = None
                while result is None:
                    with self._lock:
                        ctx = self.supervisor.goal_context()
                    check = check_goal(entry, ctx)
                    with self._lock:
                        result = self.supervisor.hand_over(check, self.now_s())
                ok, why = result
                what = "goal pose" if entry.source == "goal_pose" else "goal"
                if ok:
                    self.get_logger().info(why if what == "goal" else f"goal pose: {why}")
                    shape = check.resolved is not None and check.resolved.request.kind == "shape"
                    if shape and entry.source != "goal_pose":
                        self._remember_shape(check.resolved)
                elif check.unexpected:
                    self.get_logger().error(f"{what} {entry.seq} rejected by an unexpected error: {why}")
                else:
                    self.get_logger().warning(f"{what} {entry.seq} rejected: {why}")
            except Exception as ex:  # never lose the goal thread (check_goal itself never raises)
                self.get_logger().error(f"goal {entry.seq} could not be handled: {type(ex).__name__}: {ex}")

    def _on_goal_pose(self, msg: Any) -> None:
        """A goal pose (RViz/Foxglove "2D Goal Pose"): the formation of ``goal_pose.*`` placed there."""
        gp = self.settings.goal_pose
        now = self.now_s()
        st = msg.header.stamp
        gid = f"goal_pose@{int(st.sec)}.{int(st.nanosec):09d}"
        p, q = msg.pose.position, msg.pose.orientation
        try:
            req = goal_from_pose(
                str(msg.header.frame_id),
                (p.x, p.y, p.z),
                (q.x, q.y, q.z, q.w),
                gp.shape,
                gp.spacing_m,
                None if gp.leader == "auto" else gp.leader,
                gid,
            )
        except GoalError as ex:  # counted and reported by the goal thread, like any rejection
            self.supervisor.inbox.put("", now, "goal_pose", GoalError(str(ex), gid))
            return
        self.supervisor.inbox.put(req.to_json(), now, "goal_pose")

    def _remember_shape(self, resolved: Any) -> None:
        """An accepted JSON shape goal sets the shape a goal pose places (the ``goal_pose.*``
        parameters, so that they show what the next goal pose does)."""
        req = resolved.request
        result = self.set_parameters(
            [
                Parameter("goal_pose.shape", value=str(req.shape)),
                Parameter("goal_pose.spacing_m", value=float(req.spacing)),
                Parameter("goal_pose.leader", value=str(resolved.formation.leader)),
            ]
        )
        refused = [r.reason for r in result if not r.successful]
        if refused:
            self.get_logger().warning(f"goal_pose parameters not updated: {refused[0]}")

    def _on_obstacles(self, msg: Any) -> None:
        updates, errors = obstacles_from_msg(msg)
        now = self.now_s()
        with self._lock:
            lines = self.supervisor.on_obstacles(updates, errors, now)
        for line in lines:
            self.get_logger().info(line)
        for e in errors:
            self.get_logger().warning(f"obstacle refused: {e}", throttle_duration_sec=2.0)

    # -- the replan worker ------------------------------------------------------------------------------

    def _run(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            period = 1.0 / self.settings.replan_rate_hz  # a live parameter
            try:
                self._replan_once()
            except Exception as ex:  # keep replanning; report every unexpected failure
                self.get_logger().error(f"replan failed: {type(ex).__name__}: {ex}\n{traceback.format_exc()}")
                with self._lock:
                    self.supervisor.on_plan_error(f"{type(ex).__name__}: {ex}")
                self._publish_status(self.now_s())
            next_t += period
            delay = next_t - time.monotonic()
            if delay < 0:  # overran: start the next tick now, do not try to catch up
                next_t = time.monotonic()
                delay = 0.0
            self._stop.wait(delay)

    def _replan_once(self) -> None:
        self._take_planner_update()
        now = self.now_s()
        with self._lock:
            tick: Tick = self.supervisor.tick(now)
        if tick.world is not None:  # the obstacles changed: used from this replan on
            self.planner.set_world(tick.world)
            self.publish_world(tick.world)  # and by every driver's safety filter
        if tick.goal_update is not None:
            self.planner.set_goals(dict(tick.goal_update.goals), tick.goal_update.formation)
        if tick.action is Action.PLAN:
            assert tick.poses is not None
            if tick.reset:
                self.planner.reset()
            keep_clear = getattr(self.planner, "set_uncontrolled", None)
            if callable(keep_clear):  # the others keep clear of a robot that left its plan
                ids = self.scenario.ids
                keep_clear(
                    {rid: (tick.poses[ids.index(rid), :2], vel) for rid, vel in tick.uncontrolled.items()}
                )
            result = self.planner.plan(tick.t0, tick.poses)
            exact = tick.t0_ns if result.plan.t0 == tick.t0 else None
            if not self._publish_plan(result.plan, exact):
                return
            with self._lock:
                self.supervisor.on_plan_result(result, tick, self.now_s())
        elif tick.action is Action.HOLD:
            assert tick.hold is not None
            if not self._publish_plan(tick.hold):
                return
            with self._lock:
                self.supervisor.on_hold_published(tick, self.now_s())
        self._note_uncontrolled(tick)
        self._save_goal(force=tick.goal_update is not None)
        now = self.now_s()
        self._publish_status(now)
        if now - self._last_markers >= self.settings.markers_period_s:
            self._last_markers = now
            with self._lock:
                specs = self.supervisor.markers(now)
            self._markers_pub.publish(markers_to_msg(specs, int(now * 1e9)))

    def publish_world(self, world: World) -> None:
        """Tell every driver's safety filter the obstacles (latched on ``/formation/world``)."""
        self._world_pub.publish(string_msg(world_to_json(world_info(self.scenario, world))))

    def _publish_plan(self, plan: Any, t0_ns: int | None = None, last: bool = False) -> bool:
        """Publish one Path per robot; ``t0_ns`` is the exact first stamp (the pose stamp a new plan was
        made from). Without it a plan on the grid of a recent exactly stamped one (a fallback: that plan
        trimmed, perhaps after holds in between) is stamped from that grid, so its pose stamps equal
        the ones already sent. Returns False (nothing published) once the stop plan is out; ``last``
        publishes the stop plan itself."""
        with self._pub_lock:
            if self._closing:
                return False
            self._closing = last
            self._publish_paths(plan, t0_ns)
            return True

    def _publish_paths(self, plan: Any, t0_ns: int | None) -> None:
        if t0_ns is None:
            on_grid = (t0_ns_on_grid(plan.t0, plan.dt, *anchor) for anchor in reversed(self._grids))
            t0_ns = next((ns for ns in on_grid if ns is not None), None)
        if t0_ns is not None:
            self._grids.append((plan.t0, t0_ns))
        for rid, path in plan_to_paths(plan, t0_ns=t0_ns).items():
            self._plan_pubs[rid].publish(path)

    def _publish_status(self, now: float) -> None:
        with self._lock:
            text = self.supervisor.status(now).to_json()
        self._status_pub.publish(string_msg(text))

    def _publish_diagnostics(self) -> None:
        now = self.now_s()
        with self._lock:
            report = self.supervisor.diagnostics(self.get_fully_qualified_name(), now)
        self._diag_pub.publish(diagnostics_to_msg([report], int(now * 1e9)))

    def _note_uncontrolled(self, tick: Tick) -> None:
        ids = tuple(sorted(tick.uncontrolled))
        if ids == self._uncontrolled:
            return
        new = [i for i in ids if i not in self._uncontrolled]
        if new:
            v = ", ".join(
                f"{i} at ({tick.uncontrolled[i][0]:.2f}, {tick.uncontrolled[i][1]:.2f}) m/s" for i in new
            )
            self.get_logger().warning(f"not following its plan: {v}")
        back = [i for i in self._uncontrolled if i not in ids]
        if back:
            self.get_logger().info(f"following its plan again: {back}")
        self._uncontrolled = ids

    # -- the goal across restarts -----------------------------------------------------------------------

    def _restore(self) -> None:
        path = self._state_path
        if path is None or not self.settings.restore_goal:
            return
        try:
            saved = load_goal_state(path)
        except GoalStateError as ex:
            self.get_logger().warning(f"not restoring a goal: {ex}")
            return
        if saved is None:
            return
        with self._lock:
            ok, why = self.supervisor.restore_goal(saved, time.time(), self.now_s(), str(path))
        (self.get_logger().info if ok else self.get_logger().warning)(why)

    def _save_goal(self, force: bool) -> None:
        path = self._state_path
        if path is None or (
            not force and time.monotonic() - self._last_saved < self.settings.goal_state_period_s
        ):
            return
        with self._lock:
            saved = self.supervisor.saved_goal(time.time())
        if saved is None:
            return
        self._last_saved = time.monotonic()
        try:
            save_goal_state(path, saved)
        except OSError as ex:
            self.get_logger().warning(f"cannot keep the goal in {path}: {ex}", throttle_duration_sec=60.0)

    # -- shutdown -------------------------------------------------------------------------------------

    def on_shutdown(self) -> None:
        """Send every robot the stop plan (first), then stop the replan worker."""
        self._stop.set()
        self.supervisor.inbox.wake()
        with self._lock:
            plan = self.supervisor.stop_plan(self.now_s())
        if plan is not None and self._publish_plan(plan, last=True):
            end = time.monotonic() + 0.5  # let the reliable stop plans reach the drivers before exit
            for pub in self._plan_pubs.values():
                pub.wait_for_all_acked(Duration(seconds=max(0.0, end - time.monotonic())))
            self.get_logger().info("stopping: stop plans sent, every driver commands zero")
        with self._pub_lock:
            self._closing = True
        if self._worker.is_alive():
            self._worker.join(timeout=5.0)
        if self._goal_thread.is_alive():
            self._goal_thread.join(timeout=2.0)
        close = getattr(self.planner, "close", None)
        if callable(close):
            close()  # the solver process

    def destroy_node(self) -> None:
        self.on_shutdown()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``formation-planner``; returns the exit status (2 for bad parameters)."""
    from formation_msgs_py.runtime import node_main

    # The solve runs on the node's worker thread, so a single-threaded executor never waits for it.
    return node_main(PROG, __doc__, lambda: [PlannerNode()], argv, errors=(ImportError,))


if __name__ == "__main__":
    sys.exit(main())
