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
``/formation/estop``       std_msgs/Bool                    subscribed (absolute: one stop for all),
                                                            transient local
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
    plan_to_paths,
    pose_from_msg,
    stamp_to_ns,
    string_msg,
    t0_ns_on_grid,
)
from formation_msgs_py.qos import profile
from formation_msgs_py.runtime import declare_settings

from ..deadline import DeadlinePlanner
from ..planner import Planner, make_planner
from ..scenario import Scenario, load_scenario
from .goal_state import GoalStateError, goal_state_path, load_goal_state, save_goal_state
from .settings import PlannerNodeSettings, resolve_config_path
from .supervisor import Action, PoseSample, Supervisor, Tick, check_goal

PROG = "formation-planner"


def configured_scenario(settings: PlannerNodeSettings) -> Scenario:
    """The scenario file of ``settings`` with the overrides applied to the planner that runs."""
    scen = load_scenario(resolve_config_path(settings.scenario_file, "scenario_file"))
    kind = scen.planner.kind.value if settings.planner == "scenario" else settings.planner
    block = getattr(scen.planner, kind)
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
    if over:
        block = dataclasses.replace(block, **over)
        block.validate(f"planner.{kind} (ROS parameter overrides)")
        scen = dataclasses.replace(scen, planner=dataclasses.replace(scen.planner, **{kind: block}))
    return scen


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

        self.settings: PlannerNodeSettings = declare_settings(self, PlannerNodeSettings, "formation_planner")
        s = self.settings
        scen = configured_scenario(s)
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
        self._lock = threading.Lock()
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
            String, names.relative(names.GOAL_TOPIC), self._on_goal, profile(goal_qos), raw=True
        )
        self._goal_thread = threading.Thread(
            target=self._goal_loop, name="formation_planner_goals", daemon=True
        )
        self._goal_thread.start()
        self.create_subscription(
            Bool, names.ESTOP_TOPIC, self._on_estop, profile(names.subscription_qos(names.ESTOP_QOS))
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
                if ok:
                    self.get_logger().info(why)
                elif check.unexpected:
                    self.get_logger().error(f"goal {entry.seq} rejected by an unexpected error: {why}")
                else:
                    self.get_logger().warning(f"goal {entry.seq} rejected: {why}")
            except Exception as ex:  # never lose the goal thread (check_goal itself never raises)
                self.get_logger().error(f"goal {entry.seq} could not be handled: {type(ex).__name__}: {ex}")

    # -- the replan worker ------------------------------------------------------------------------------

    def _run(self) -> None:
        period = 1.0 / self.settings.replan_rate_hz
        next_t = time.monotonic()
        while not self._stop.is_set():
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
        now = self.now_s()
        with self._lock:
            tick: Tick = self.supervisor.tick(now)
        if tick.goal_update is not None:
            self.planner.set_goals(dict(tick.goal_update.goals), tick.goal_update.formation)
        if tick.action is Action.PLAN:
            assert tick.poses is not None
            if tick.reset:
                self.planner.reset()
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
                specs = self.supervisor.markers()
            self._markers_pub.publish(markers_to_msg(specs, int(now * 1e9)))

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
