"""Simulated JetBots (pure): unicycles that integrate the velocity commands they receive.

:class:`SimLab` keeps every robot's true pose and its queue of commands. A command received at ``t``
takes effect at ``t + cmd_latency_s`` and stays in force until the next one (like the JetBot's motor
HAT, which keeps its last throttle: stopping is the driver's job). :meth:`SimLab.advance` integrates
exactly (arcs of constant ``v``, ``omega``) through every command change up to the requested time,
with the speeds reduced by ``slip`` and optional position noise while moving; :meth:`SimLab.measure`
returns the poses a camera would see (optional Gaussian noise).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ..dynamics import integrate_exact
from .settings import SimNodeSettings

FloatArray = NDArray[np.float64]


class SimLab:
    """Simulated robots ``ids`` starting at ``starts`` (R, 3) at time ``t0`` (s)."""

    def __init__(self, ids: Sequence[str], starts: FloatArray, settings: SimNodeSettings, t0: float) -> None:
        self.ids = tuple(ids)
        self.settings = settings
        self.state = np.array(starts, dtype=float).reshape(len(self.ids), 3)
        self.t = float(t0)
        self._cmd = np.zeros((len(self.ids), 2))  # in force now
        self._expires = np.full(len(self.ids), math.inf)  # when the command in force times out
        # (takes effect at, v, omega) per robot, in time order
        self._queue: list[deque[tuple[float, float, float]]] = [deque() for _ in self.ids]
        self.estopped = False
        #: per robot: commands that timed out (the robot stopped because its commands stopped)
        self.timeouts_of = [0] * len(self.ids)
        self.rng = np.random.default_rng(settings.seed)

    def index(self, robot_id: str) -> int:
        return self.ids.index(robot_id)

    def command(self, robot_id: str, v: float, omega: float, t_received: float) -> None:
        """A ``cmd_vel`` for ``robot_id`` received at ``t_received`` (s); non-finite values are ignored,
        and so is every command while the e-stop stands."""
        if not (math.isfinite(v) and math.isfinite(omega)) or self.estopped:
            return
        q = self._queue[self.index(robot_id)]
        t_eff = max(t_received + self.settings.cmd_latency_s, self.t)
        if q and t_eff < q[-1][0]:
            t_eff = q[-1][0]
        q.append((t_eff, float(v), float(omega)))

    def estop(self, engaged: bool, t: float) -> None:
        """The e-stop at time ``t`` (s): engaged, every robot stops ``cmd_latency_s`` later and commands
        are ignored until a release; after the release a robot waits for its next command."""
        if engaged == self.estopped:
            return
        self.advance(t)  # what was commanded before the stop happens
        self.estopped = engaged
        if engaged:
            t_eff = max(t + self.settings.cmd_latency_s, self.t)
            for q in self._queue:
                q.clear()
                q.append((t_eff, 0.0, 0.0))

    @property
    def timeouts(self) -> int:
        """Commands of every robot that timed out."""
        return sum(self.timeouts_of)

    def current_command(self, robot_id: str) -> tuple[float, float]:
        c = self._cmd[self.index(robot_id)]
        return float(c[0]), float(c[1])

    def _integrate(self, r: int, h: float) -> None:
        if h <= 0:
            return
        keep = 1.0 - self.settings.slip
        v, w = self._cmd[r] * keep
        x = integrate_exact(self.state[r : r + 1], np.array([v]), np.array([w]), h)
        if self.settings.process_noise > 0 and abs(v) > 1e-9:
            x[0, :2] += self.rng.normal(0.0, self.settings.process_noise * math.sqrt(h), 2)
        self.state[r] = x[0]

    def advance(self, t: float) -> None:
        """Integrate every robot up to time ``t`` (s); a ``t`` in the past does nothing."""
        if t <= self.t:
            return
        timeout = self.settings.cmd_timeout_s
        for r, q in enumerate(self._queue):
            tr = self.t
            while True:
                t_next = q[0][0] if q and q[0][0] <= t else math.inf
                if self._expires[r] <= min(t_next, t):  # the command in force times out first
                    te = max(float(self._expires[r]), tr)
                    self._integrate(r, te - tr)
                    tr = te
                    if np.any(self._cmd[r] != 0.0):
                        self.timeouts_of[r] += 1
                    self._cmd[r] = (0.0, 0.0)
                    self._expires[r] = math.inf
                    continue
                if t_next > t:
                    break
                tc, v, w = q.popleft()
                self._integrate(r, tc - tr)
                tr = max(tr, tc)
                self._cmd[r] = (v, w)
                self._expires[r] = tc + timeout
            self._integrate(r, t - tr)
        self.t = float(t)

    def truth(self) -> FloatArray:
        """True poses (R, 3), headings wrapped to [-pi, pi)."""
        out = self.state.copy()
        out[:, 2] = (out[:, 2] + math.pi) % (2 * math.pi) - math.pi
        return out

    def measure(self) -> FloatArray:
        """Poses as a camera sees them: the truth plus the configured noise."""
        out = self.truth()
        s = self.settings
        if s.pose_noise_m > 0:
            out[:, :2] += self.rng.normal(0.0, s.pose_noise_m, (len(self.ids), 2))
        if s.heading_noise_rad > 0:
            out[:, 2] += self.rng.normal(0.0, s.heading_noise_rad, len(self.ids))
        return out
