"""Plans and planner results shared by every planner, the simulator and the ROS node.

Entry points
------------
:class:`Plan`
    A joint, time-stamped plan: every robot's states on one common time grid, so that two robots move
    linearly relative to each other between samples (what makes between-sample checks exact).
:class:`PlanResult`
    What a replan returns: the plan to execute, an honest :class:`PlanStatus`, the solve time.
:class:`PlanStatus`
    ``OPTIMAL``, ``FEASIBLE`` (a new plan, optimality not proven within the time limit), ``REACTIVE``
    (no verified solver plan in time, or the planner is stuck: the reactive mode's plan), ``FALLBACK``
    (no new plan: the previous, still collision-free plan, trimmed), ``INFEASIBLE`` (no safe motion
    found: hold in place).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from types import MappingProxyType

import numpy as np
from numpy.typing import NDArray

from .exceptions import ProblemDefinitionError

FloatArray = NDArray[np.float64]


class PlanStatus(str, Enum):
    """Outcome of one replan."""

    OPTIMAL = "optimal"
    FEASIBLE = "feasible_within_limit"
    REACTIVE = "reactive"
    FALLBACK = "fallback"
    INFEASIBLE = "infeasible"

    @property
    def is_new_plan(self) -> bool:
        """True when the solver produced a new plan this replan."""
        return self in (PlanStatus.OPTIMAL, PlanStatus.FEASIBLE)


@dataclass(frozen=True, eq=False)
class Plan:
    """A joint plan on the time grid ``t0 + k * dt``, k = 0..N.

    Attributes
    ----------
    ids : tuple of str
        Robot ids, in the order of the arrays' first axis.
    t0 : float
        Time of the first sample, s (the planner's clock; the ROS node uses ROS time).
    dt : float
        Sample period, s.
    states : ndarray, shape (R, N+1, 3)
        Planned ``(x, y, theta)`` per robot and sample, metres and radians (heading unwrapped).
    inputs : ndarray, shape (R, N, 2)
        Planned ``(v, omega)`` held over each step, m/s and rad/s. After the last sample the plan is
        at rest.
    """

    ids: tuple[str, ...]
    t0: float
    dt: float
    states: FloatArray
    inputs: FloatArray

    def __post_init__(self) -> None:
        R = len(self.ids)
        if self.states.ndim != 3 or self.states.shape[0] != R or self.states.shape[2] != 3:
            raise ProblemDefinitionError(
                f"plan states must have shape ({R}, N+1, 3), got {self.states.shape}"
            )
        N = self.states.shape[1] - 1
        if self.inputs.shape != (R, N, 2):
            raise ProblemDefinitionError(
                f"plan inputs must have shape ({R}, {N}, 2), got {self.inputs.shape}"
            )
        if not (self.dt > 0 and math.isfinite(self.t0)):
            raise ProblemDefinitionError(f"plan needs dt > 0 and a finite t0, got dt={self.dt}, t0={self.t0}")

    @property
    def horizon(self) -> int:
        return self.states.shape[1] - 1

    @property
    def times(self) -> FloatArray:
        return np.asarray(self.t0 + self.dt * np.arange(self.horizon + 1))

    @property
    def t_end(self) -> float:
        return self.t0 + self.dt * self.horizon

    def index(self, robot_id: str) -> int:
        return self.ids.index(robot_id)

    def sample(self, t: float) -> FloatArray:
        """States of every robot at time ``t`` (R, 3): linear between samples, held outside the plan."""
        s = (t - self.t0) / self.dt
        if s <= 0:
            return np.asarray(self.states[:, 0].copy())
        if s >= self.horizon:
            return np.asarray(self.states[:, -1].copy())
        k = math.floor(s)
        f = s - k
        return np.asarray((1 - f) * self.states[:, k] + f * self.states[:, k + 1])

    def input_at(self, t: float) -> FloatArray:
        """Planned inputs (R, 2) in force at ``t`` (zero before the start and after the end)."""
        s = (t - self.t0) / self.dt
        if s < 0 or s >= self.horizon:
            return np.zeros((len(self.ids), 2))
        return np.asarray(self.inputs[:, math.floor(s)].copy())

    def trimmed(self, t: float) -> Plan:
        """The plan with the whole steps that ended before ``t`` dropped, padded at rest.

        The original samples are kept (the first one may lie up to ``dt`` before ``t``), so the path
        geometry and the timing are unchanged: resampling on a shifted grid would cut corners between
        samples, and a plan that was collision-free between its samples would no longer be.
        """
        N = self.horizon
        m = math.floor((t - self.t0) / self.dt + 1e-9)
        m = min(max(m, 0), N)
        if m == 0:
            return self
        st = np.concatenate([self.states[:, m:], np.repeat(self.states[:, -1:], m, axis=1)], axis=1)
        u = np.concatenate([self.inputs[:, m:], np.zeros((len(self.ids), m, 2))], axis=1)
        return Plan(self.ids, self.t0 + m * self.dt, self.dt, st, u)

    def resampled(self, t: float, horizon: int | None = None) -> tuple[FloatArray, FloatArray]:
        """States (R, H+1, 3) and inputs (R, H, 2) on the grid ``t + k dt``: a linearisation point,
        not a safe plan (interpolating on a shifted grid cuts corners)."""
        H = self.horizon if horizon is None else horizon
        ts = t + self.dt * np.arange(H + 1)
        states = np.stack([self.sample(float(tk)) for tk in ts], axis=1)
        inputs = np.stack([self.input_at(float(tk)) for tk in ts[:-1]], axis=1)
        return states, inputs

    def hold(self) -> Plan:
        """Every robot at rest at its first sample for the whole horizon."""
        st = np.repeat(self.states[:, :1], self.horizon + 1, axis=1)
        return Plan(self.ids, self.t0, self.dt, st, np.zeros_like(self.inputs))

    @staticmethod
    def at_rest(ids: tuple[str, ...], t0: float, dt: float, horizon: int, poses: FloatArray) -> Plan:
        """A plan that holds ``poses`` (R, 3) for ``horizon`` steps."""
        p = np.asarray(poses, dtype=float).reshape(len(ids), 3)
        st = np.repeat(p[:, None, :], horizon + 1, axis=1)
        return Plan(ids, t0, dt, st, np.zeros((len(ids), horizon, 2)))


@dataclass(frozen=True, eq=False)
class PlanResult:
    """The answer of one replan.

    Attributes
    ----------
    status : PlanStatus
        What happened, honestly: only ``OPTIMAL`` and ``FEASIBLE`` are new solver plans.
    plan : Plan
        The plan to execute now. Always collision-free against the planner's geometry: for
        ``FALLBACK`` it is the previous plan trimmed; for ``INFEASIBLE`` every robot holds.
    solve_time_s : float
        Wall-clock time of the whole replan, s.
    message : str
        Why the status is what it is (solver status, attempts, verification failures).
    objective : float or None
        Objective value of the solved problem, when there is one.
    stats : mapping
        Figures of the solve (binaries, rows, iterations, LP and MIP times...).
    """

    status: PlanStatus
    plan: Plan
    solve_time_s: float
    message: str = ""
    objective: float | None = None
    stats: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
