"""A planner with a hard deadline: the optimiser runs in a worker process, the answer comes in time.

A solver's own wall-clock limit is not a guarantee: model building, a HiGHS or OSQP call that does not
look at the clock often, the garbage collector, or a machine whose other core runs the camera can make
a replan overrun (195 ms were measured against a 65 ms limit on a loaded base station). Whatever the
solver does, a replan must end with a verified plan by its deadline.

:class:`DeadlinePlanner` keeps the optimiser in a worker process (a fresh interpreter, ``python -m
formation_planner.deadline``: it shares nothing with the ROS process but a socket). Each
:meth:`~DeadlinePlanner.plan` sends the poses to the worker and,
while the worker solves on another core, computes the reactive mode's plan here
(:meth:`formation_planner.receding.RecedingPlanner.safe_fallback`). The worker's answer is taken if it
comes by the deadline; otherwise the reactive plan is (status ``REACTIVE``, message "deadline"), the
late answer is dropped when it comes, and the worker is told to continue from the plan the robots
actually got. A worker that dies is restarted with the goals in force; until it is back, every replan
is the reactive mode's. The worker only ever solves the newest request (older ones waiting in the pipe
are skipped), so an overrun never piles up.

Entry points
------------
:class:`DeadlinePlanner`
    The :class:`~formation_planner.planner.Planner` protocol, plus :meth:`~DeadlinePlanner.close` and
    the counters :attr:`~DeadlinePlanner.deadline_misses`, :attr:`~DeadlinePlanner.replans`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import socket
import subprocess
import sys
import time
import traceback
from collections.abc import Mapping, Sequence
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .plan import Plan, PlanResult, PlanStatus
from .planner import make_planner
from .receding import RecedingPlanner, poses_array
from .scenario import Formation, Scenario
from .settings import PlannerKind, RecedingSettings
from .world import World

#: Seconds a worker may take to start (imports of the solver stack) before a replan stops waiting.
_START_TIMEOUT_S = 60.0


def _plain(res: PlanResult) -> PlanResult:
    """``res`` with its stats as a plain dict (a mappingproxy does not pickle)."""
    return PlanResult(res.status, res.plan, res.solve_time_s, res.message, res.objective, dict(res.stats))


#: Seconds kept back from a request's deadline for sending the answer back.
_IPC_MARGIN_S = 0.004


def _worker(conn: Any) -> None:
    """The worker process: solve the newest plan request within what is left of its deadline (a
    request whose deadline has passed is skipped); apply goals, resets and adopted plans."""
    _, scenario, kind = conn.recv()
    planner = make_planner(scenario, kind)
    if isinstance(planner, RecedingPlanner):
        planner.recover_locally = False  # the node has its own reactive plan ready: answer at once
    base = planner.settings if isinstance(planner, RecedingPlanner) else None
    conn.send(("ready",))
    while True:
        try:
            msgs = [conn.recv()]
            while conn.poll():
                msgs.append(conn.recv())
        except (EOFError, OSError):
            return  # the parent is gone
        newest = None
        for m in msgs:
            if m[0] == "stop":
                return
            if m[0] == "goals":
                planner.set_goals(m[1], m[2])
            elif m[0] == "world" and isinstance(planner, RecedingPlanner):
                planner.set_world(m[1])
            elif m[0] == "uncontrolled" and isinstance(planner, RecedingPlanner):
                planner.set_uncontrolled(m[1])
            elif m[0] == "reset":
                planner.reset()
            elif m[0] == "settings" and isinstance(planner, RecedingPlanner):
                planner.set_settings(m[1])  # run-time tuning: the time limits
                base = m[1]
            elif m[0] == "plan":
                newest = m
                if m[5] is not None and isinstance(planner, RecedingPlanner):
                    planner.last_plan = m[5]  # what the robots were sent instead of a late answer
        if newest is None:
            continue
        _, seq, t, poses, until, _adopt = newest
        left = until - time.monotonic() - _IPC_MARGIN_S
        cold = isinstance(planner, RecedingPlanner) and planner.cold
        if left < 0.005 and not cold:
            conn.send(("late", seq, None))
            continue
        if isinstance(planner, RecedingPlanner) and base is not None:
            # a warm replan gets what is left of the deadline; a cold CCILQ solve keeps its own budget
            # (its late answer is dropped, but it warm-starts the replans that follow)
            planner.settings = dataclasses.replace(base, time_limit=min(base.time_limit, left))
        try:
            res = planner.plan(t, poses)
            conn.send(("result", seq, _plain(res)))
        except Exception as ex:  # report it; the node falls back for this replan
            conn.send(("error", seq, f"{type(ex).__name__}: {ex}\n{traceback.format_exc(limit=3)}"))


class DeadlinePlanner:
    """``make_planner(scenario, kind)`` in a worker process, with a hard deadline per replan.

    Parameters
    ----------
    scenario : Scenario
    kind : PlannerKind or str, optional
        Planner kind (default: the scenario's).
    deadline : float
        Seconds from the start of :meth:`plan` by which it returns, s.

    Attributes
    ----------
    replans : int
        Replans so far.
    deadline_misses : int
        Replans whose worker answer did not come by the deadline (the reactive plan was taken).
    worker_restarts : int
        Times the worker was restarted (it died or could not start).
    """

    def __init__(
        self, scenario: Scenario, kind: PlannerKind | str | None = None, deadline: float = 0.08
    ) -> None:
        self.shadow: RecedingPlanner = make_planner(scenario, kind)  # type: ignore[assignment]
        self.kind = self.shadow.kind
        self.scenario = scenario
        self.deadline = float(deadline)
        self.replans = 0
        self.deadline_misses = 0
        self.worker_restarts = 0
        self._seq = 0
        self._adopt: Plan | None = None
        self._goals: tuple[Mapping[str, Sequence[float]], Formation | None] | None = None
        self._world: World | None = None
        self._uncontrolled: dict[str, tuple[list[float], list[float]]] = {}
        self._proc: subprocess.Popen[bytes] | None = None
        self._conn: Any = None
        self._ready = False
        self._start()

    # -- the worker ------------------------------------------------------------------------------

    def _start(self) -> None:
        mine, theirs = socket.socketpair()
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "formation_planner.deadline", str(theirs.fileno())],
            pass_fds=(theirs.fileno(),),
            stdin=subprocess.DEVNULL,
        )
        theirs.close()
        self._conn = Connection(mine.detach())
        self._send(("init", self.scenario, self.kind.value))
        self._ready = False
        self._start_t = time.monotonic()

    def _alive(self) -> bool:
        if self._proc is not None and self._proc.poll() is None:
            return True
        # died: start a new one with the goals in force (it answers once its imports are done)
        self.worker_restarts += 1
        self._start()
        if self._goals is not None:
            self._send(("goals", *self._goals))
        if self._world is not None:
            self._send(("world", self._world))
        if self._uncontrolled:
            self._send(("uncontrolled", self._uncontrolled))
        return False

    def _send(self, msg: tuple[Any, ...]) -> bool:
        try:
            self._conn.send(msg)
            return True
        except (OSError, ValueError, BrokenPipeError):
            return False

    def _receive_until(self, seq: int, until: float) -> tuple[str, Any] | None:
        """The worker's answer to request ``seq`` by the ``perf_counter`` time ``until``, or None;
        answers to older requests are dropped."""
        while True:
            left = until - time.perf_counter()
            try:
                if not self._conn.poll(max(left, 0.0)):
                    return None
                msg = self._conn.recv()
            except (EOFError, OSError):
                return None
            if msg[0] == "ready":
                self._ready = True
                continue
            if msg[1] == seq:
                return msg[0], msg[2]

    # -- the Planner protocol --------------------------------------------------------------------

    @property
    def dt(self) -> float:
        return self.shadow.dt

    def set_goals(self, goals: Mapping[str, Sequence[float]], formation: Formation | None = None) -> None:
        self.shadow.set_goals(goals, formation)  # validates; raises and keeps the old goals on a bad one
        self.scenario = self.shadow.scenario
        self._goals = (dict(goals), formation)
        self._send(("goals", dict(goals), formation))

    def set_world(self, world: World) -> None:
        """The obstacles from the next replan on (both here and in the worker)."""
        self.shadow.set_world(world)
        self._world = world
        self._send(("world", world))

    def set_uncontrolled(self, bodies: Mapping[str, tuple[ArrayLike, ArrayLike]]) -> None:
        """Robots that left their plans (see :meth:`RecedingPlanner.set_uncontrolled`)."""
        plain = {
            k: (
                np.asarray(p, dtype=float).reshape(2).tolist(),
                np.asarray(v, dtype=float).reshape(2).tolist(),
            )
            for k, (p, v) in bodies.items()
        }
        if plain == self._uncontrolled:
            return
        self.shadow.set_uncontrolled(plain)
        self._uncontrolled = plain
        self._send(("uncontrolled", plain))

    def set_settings(self, settings: RecedingSettings) -> None:
        """New time limits (:meth:`RecedingPlanner.set_settings`) from the next replan on, here and in
        the worker (a restarted worker starts with them)."""
        self.shadow.set_settings(settings)
        scen = self.shadow.scenario  # what a restarted worker is given (goals in force included)
        blocks: dict[str, Any] = {self.kind.value: settings}
        self.shadow.scenario = dataclasses.replace(scen, planner=dataclasses.replace(scen.planner, **blocks))
        self.scenario = self.shadow.scenario
        self._send(("settings", settings))

    def reset(self) -> None:
        self.shadow.reset()
        self._adopt = None
        self._send(("reset",))

    def plan(self, t: float, poses: ArrayLike) -> PlanResult:
        """The worker's answer if it comes within :attr:`deadline`, else the reactive mode's plan
        (computed here while the worker solves)."""
        t_start = time.perf_counter()
        until = t_start + self.deadline
        x0 = poses_array(self.scenario, poses)
        self.replans += 1
        self._seq += 1
        seq = self._seq
        sent = self._alive() and self._send(
            ("plan", seq, float(t), x0, time.monotonic() + self.deadline, self._adopt)
        )
        self._adopt = None
        local = self.shadow.safe_fallback(t, x0, f"deadline {self.deadline * 1e3:.0f} ms passed", t_start)
        answer = self._receive_until(seq, until) if sent else None
        if answer is not None and answer[0] == "result" and answer[1].status is not PlanStatus.INFEASIBLE:
            res: PlanResult = answer[1]
            self.shadow.last_plan = res.plan
            return PlanResult(
                res.status, res.plan, time.perf_counter() - t_start, res.message, res.objective, res.stats
            )
        self.deadline_misses += 1
        why = local.message
        if answer is not None and answer[0] == "error":
            why = f"{why}; solver error: {str(answer[1])[:200]}"
        elif answer is not None and answer[0] == "result":
            why = f"reactive mode: the solver had no verified plan ({answer[1].message[:200]})"
        elif answer is not None:
            why = f"{why} (the solver had no time left)"
        elif not self._ready and time.monotonic() - self._start_t < _START_TIMEOUT_S:
            why = f"{why} (solver process starting)"
        self._adopt = local.plan
        stats = {**dict(local.stats), "deadline_miss": 1.0 if answer is None or answer[0] == "late" else 0.0}
        return PlanResult(local.status, local.plan, time.perf_counter() - t_start, why, None, stats)

    def close(self) -> None:
        """Stop the worker (it is a daemon: it also ends with this process)."""
        self._send(("stop",))
        if self._proc is not None:
            try:
                self._proc.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait(timeout=2.0)
        with contextlib.suppress(OSError):
            self._conn.close()

    @property
    def miss_fraction(self) -> float:
        return self.deadline_misses / self.replans if self.replans else 0.0

    def __del__(self) -> None:  # pragma: no cover - best effort at interpreter exit
        with contextlib.suppress(Exception):
            self.close()


def _main(argv: list[str]) -> int:
    """``python -m formation_planner.deadline FD``: the worker on the inherited socket ``FD``."""
    try:  # die with the parent (Linux): a killed node leaves no solver running
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    conn = Connection(int(argv[0]))
    try:
        _worker(conn)
    finally:
        conn.close()
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
