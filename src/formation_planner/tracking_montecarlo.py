"""Monte Carlo check of a plan's chance constraints with the robots as they run (pure, no ROS).

A CCILQ plan promises ``P(sd(p_i,k) >= c) >= 1 - epsilon`` and ``P(||p_i,k - p_j,k|| >= d) >= 1 - delta``
at every step for robots that *track* it. This module rolls out the simulator's robot model many
times with the real driver law and counts how often each promise is broken.

Entry points
------------
:func:`rollout_tracking`
    Noisy rollouts of robots tracking fixed plans: the driver's law
    (:func:`jetbot_driver.controller.reference_at` and :func:`~jetbot_driver.controller.tracking_command`)
    every control period on the true pose, each command held (zero-order hold) over the simulator's
    integration steps of exact unicycle motion (:func:`formation_planner.dynamics.integrate_exact`), the
    simulator's process noise after each (:func:`formation_planner.sim.add_process_noise`).
:func:`driver_monte_carlo`
    Those rollouts for a solved :class:`~formation_planner.ccilq.CcilqProblem`, with the problem's noise
    model (``W`` per plan step, at rest too), judged by
    :func:`~formation_planner.ccilq.violation_report` (rates and one-sided Clopper–Pearson bounds).

What is (and is not) simulated
------------------------------
- The plan is followed open loop in the planner: no replanning during a rollout (the chance
  constraints are a promise of one plan).
- The poses the controller sees are exact (the plan's model has no measurement noise) and fresh
  (no latency; the driver's latency compensation would then be the identity).
- The control-barrier safety filter is *off*: it is a separate layer that changes commands near the
  constraint boundaries and would hide what the plan's tightening does (and the negative control).
- The control ticks are at the plan's samples (its first at the plan's start).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from jetbot_driver.controller import TrackingGains, VelocityLimits, reference_at, tracking_command

from .ccilq import CcilqProblem, CcilqResult, MonteCarloReport, violation_report
from .dynamics import integrate_exact
from .exceptions import ProblemDefinitionError
from .settings import SimSettings
from .sim import add_process_noise

FloatArray = NDArray[np.float64]


def _multiple(a: float, b: float, what: str) -> int:
    """``a / b`` as an integer >= 1, or an error naming ``what``."""
    q = a / b
    n = round(q)
    if n < 1 or abs(q - n) > 1e-6 * max(1.0, q):
        raise ProblemDefinitionError(
            f"{what} must be a whole multiple of the integration step, got {a} / {b} = {q}"
        )
    return int(n)


def rollout_tracking(
    x0: FloatArray,
    states: FloatArray,
    inputs: FloatArray,
    dt: float,
    n_rollouts: int,
    rng: np.random.Generator,
    gains: TrackingGains,
    limits: VelocityLimits,
    control_period: float,
    sim: SimSettings,
) -> FloatArray:
    """Poses (M, R, N+1, 3) at the plan samples of ``M = n_rollouts`` noisy runs tracking the plans.

    Parameters
    ----------
    x0 : ndarray, shape (R, 3)
        True start poses.
    states : ndarray, shape (R, N+1, 3)
        Planned poses at ``k dt`` (the plan starts at time 0), m and rad.
    inputs : ndarray, shape (R, N, 2)
        Planned ``(v, omega)``, the controller's feedforward.
    dt : float
        Plan step, s (a whole multiple of ``sim.step``).
    n_rollouts : int
    rng : numpy.random.Generator
    gains : TrackingGains
    limits : VelocityLimits
    control_period : float
        The driver's control period, s (a whole multiple of ``sim.step``).
    sim : SimSettings
        ``step`` (integration step, s) and the process noise (``process_noise``,
        ``process_noise_heading``, ``process_noise_at_rest``).
    """
    X0 = np.asarray(x0, dtype=float)
    S = np.asarray(states, dtype=float)
    U = np.asarray(inputs, dtype=float)
    R, N = U.shape[0], U.shape[1]
    if X0.shape != (R, 3) or S.shape != (R, N + 1, 3) or U.shape != (R, N, 2):
        raise ProblemDefinitionError(
            f"rollout_tracking: x0 (R, 3), states (R, N+1, 3), inputs (R, N, 2) expected, got "
            f"{X0.shape}, {S.shape}, {U.shape}"
        )
    M = int(n_rollouts)
    if M < 1:
        raise ProblemDefinitionError(f"rollout_tracking needs n_rollouts >= 1, got {n_rollouts}")
    h = sim.step
    per_tick = _multiple(control_period, h, "the control period")
    per_sample = _multiple(dt, h, "the plan step")
    times = dt * np.arange(N + 1)
    out = np.empty((M, R, N + 1, 3))
    out[:, :, 0] = X0
    X = np.tile(X0, (M, 1))  # (M R, 3), robot r of rollout m at m R + r
    v = np.zeros(M * R)
    w = np.zeros(M * R)
    for i in range(N * per_sample):
        if i % per_tick == 0:
            # the tick's time, nudged so that a tick on a plan sample takes that sample's step (in
            # floating point i h may fall a hair before k dt)
            t = (i // per_tick) * control_period + 1e-9 * control_period
            refs = [reference_at(times, S[r], U[r], t) for r in range(R)]
            poses = X.tolist()
            for q, pose in enumerate(poses):
                ref, vr, wr = refs[q % R]
                v[q], w[q] = tracking_command(pose, ref, vr, wr, gains, limits)
        X = integrate_exact(X, v, w, h)
        add_process_noise(X, v, sim, rng)
        if (i + 1) % per_sample == 0:
            out[:, :, (i + 1) // per_sample] = X.reshape(M, R, 3)
    return out


def driver_monte_carlo(
    problem: CcilqProblem,
    result: CcilqResult,
    n_rollouts: int,
    rng: np.random.Generator,
    gains: TrackingGains,
    control_period: float,
    step: float = 0.01,
    noise_scale: float = 1.0,
    confidence: float = 0.95,
) -> MonteCarloReport:
    """Rollouts of robots whose drivers track ``result``'s plan, judged against ``problem``'s chance
    constraints.

    The process noise is the problem's ``W`` per plan step (seed eq. 5), times ``noise_scale``: per
    integration step ``step`` a position increment ``N(0, W_xx step / dt)`` per coordinate and a
    heading increment ``N(0, W_thth step / dt)``, for moving and resting robots alike.

    Parameters
    ----------
    problem : CcilqProblem
        ``noise`` must be the same diagonal ``diag(sp^2, sp^2, sh^2)`` for every robot.
    result : CcilqResult
        A solve of ``problem``: the plan (``states``, ``inputs``).
    n_rollouts : int
    rng : numpy.random.Generator
    gains : TrackingGains
        The drivers' tracking gains.
    control_period : float
        The drivers' control period, s.
    step : float
        Integration step of the robot model, s (the simulator's).
    noise_scale : float
        Factor on the noise's standard deviations (1: the plan's model).
    confidence : float
        Of the reported one-sided Clopper–Pearson bounds.
    """
    Wn = np.asarray(problem.noise, dtype=float)
    W0 = Wn[0]
    if not (
        np.allclose(Wn, W0[None])
        and np.allclose(W0, np.diag(np.diag(W0)))
        and math.isclose(W0[0, 0], W0[1, 1], rel_tol=1e-9, abs_tol=1e-18)
    ):
        raise ProblemDefinitionError(
            "driver_monte_carlo needs the same noise diag(sp^2, sp^2, sh^2) for every robot, got "
            f"{Wn.tolist()}"
        )
    if not noise_scale >= 0:
        raise ProblemDefinitionError(f"driver_monte_carlo: noise_scale must be >= 0, got {noise_scale}")
    dt = problem.dt
    sim = SimSettings(
        step=step,
        replan_period=max(step, dt),
        process_noise=noise_scale * math.sqrt(W0[0, 0] / dt),
        process_noise_heading=noise_scale * math.sqrt(W0[2, 2] / dt),
        process_noise_at_rest=True,
    )
    limits = VelocityLimits(problem.v_max, problem.omega_max, problem.v_min)
    X = rollout_tracking(
        problem.x0, result.states, result.inputs, dt, n_rollouts, rng, gains, limits, control_period, sim
    )
    return violation_report(problem, X[:, :, 1:, :2], confidence)
