"""Unicycle model of the seed (eq. 14–17): Euler steps, rollouts, linearisation.

Entry points
------------
:func:`euler_step`, :func:`rollout`
    The seed's discrete model ``x+ = x + dt [v cos(phi), v sin(phi), omega]`` for arrays of robots.
:func:`linearise`
    ``A_k``, ``B_k`` and the affine term ``c_k`` of the first-order expansion around a nominal.
:func:`rollout_towards`
    A simple turn-and-go rollout along reference points, used as the first nominal trajectory.
:func:`integrate_exact`
    Exact (arc) integration of constant ``(v, omega)``, used by the simulated robots.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def euler_step(x: FloatArray, u: FloatArray, dt: float) -> FloatArray:
    """One Euler step for states ``x`` (..., 3) and inputs ``u`` (..., 2)."""
    out = np.array(x, dtype=float, copy=True)
    out[..., 0] += dt * u[..., 0] * np.cos(x[..., 2])
    out[..., 1] += dt * u[..., 0] * np.sin(x[..., 2])
    out[..., 2] += dt * u[..., 1]
    return out


def midpoint_step(x: FloatArray, u: FloatArray, dt: float) -> FloatArray:
    """One step with the heading at mid-step, ``x+ = x + dt v cos(phi + dt omega / 2)`` (second order).

    The Euler step moves along the heading at the start of the step, a chord that misses the arc a
    turning unicycle really drives by about ``v dt sin(omega dt / 2)`` sideways (9 mm at 0.3 m/s,
    1.5 rad/s and dt 0.2 s); the midpoint chord is the arc's own chord up to the factor
    ``sinc(omega dt / 2)`` on its length (0.4 % there).
    """
    out = np.array(x, dtype=float, copy=True)
    psi = x[..., 2] + 0.5 * dt * u[..., 1]
    out[..., 0] += dt * u[..., 0] * np.cos(psi)
    out[..., 1] += dt * u[..., 0] * np.sin(psi)
    out[..., 2] += dt * u[..., 1]
    return out


def rollout(x0: FloatArray, inputs: FloatArray, dt: float, midpoint: bool = False) -> FloatArray:
    """States (R, N+1, 3) from ``x0`` (R, 3) under ``inputs`` (R, N, 2), Euler (the seed's eq. 14) or
    midpoint steps."""
    R, N, _ = inputs.shape
    step = midpoint_step if midpoint else euler_step
    xs = np.empty((R, N + 1, 3))
    xs[:, 0] = x0
    for k in range(N):
        xs[:, k + 1] = step(xs[:, k], inputs[:, k], dt)
    return xs


def linearise(x_bar: FloatArray, u_bar: FloatArray, dt: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Jacobians of the Euler unicycle at ``(x_bar, u_bar)`` (..., 3), (..., 2).

    Returns ``A`` (..., 3, 3), ``B`` (..., 3, 2) and ``c`` (..., 3) such that
    ``f(x, u) ~= A x + B u + c`` near the nominal (seed eq. 16, plus the affine term ``c``).
    """
    phi = x_bar[..., 2]
    v = u_bar[..., 0]
    shape = phi.shape
    A = np.broadcast_to(np.eye(3), (*shape, 3, 3)).copy()
    A[..., 0, 2] = -dt * v * np.sin(phi)
    A[..., 1, 2] = dt * v * np.cos(phi)
    B = np.zeros((*shape, 3, 2))
    B[..., 0, 0] = dt * np.cos(phi)
    B[..., 1, 0] = dt * np.sin(phi)
    B[..., 2, 1] = dt
    f = euler_step(x_bar, u_bar, dt)
    c = f - np.einsum("...ij,...j->...i", A, x_bar) - np.einsum("...ij,...j->...i", B, u_bar)
    return A, B, c


def wrap(a: FloatArray | float) -> FloatArray:
    """Angles wrapped to [-pi, pi)."""
    return np.asarray((np.asarray(a) + np.pi) % (2 * np.pi) - np.pi)


def rollout_towards(
    x0: FloatArray, targets: FloatArray, dt: float, v_max: float, omega_max: float, midpoint: bool = False
) -> tuple[FloatArray, FloatArray]:
    """Turn-and-go rollout: at step k each robot heads for ``targets[:, k]`` (R, N, 2).

    Returns states (R, N+1, 3) and inputs (R, N, 2) that respect the limits: a consistent first
    nominal trajectory for the linearisation.
    """
    R, N, _ = targets.shape
    xs = np.empty((R, N + 1, 3))
    us = np.zeros((R, N, 2))
    xs[:, 0] = x0
    for k in range(N):
        d = targets[:, k] - xs[:, k, :2]
        dist = np.linalg.norm(d, axis=1)
        err = wrap(np.arctan2(d[:, 1], d[:, 0]) - xs[:, k, 2])
        err = np.where(dist < 1e-6, 0.0, err)
        w = np.clip(err / dt, -omega_max, omega_max)
        v = np.clip(dist / dt, 0.0, v_max) * np.maximum(np.cos(err), 0.0)
        us[:, k, 0] = v
        us[:, k, 1] = w
        xs[:, k + 1] = (midpoint_step if midpoint else euler_step)(xs[:, k], us[:, k], dt)
    return xs, us


def integrate_exact(x: FloatArray, v: FloatArray, omega: FloatArray, dt: float) -> FloatArray:
    """Exact unicycle motion of states (R, 3) under constant ``v``, ``omega`` (R,) for ``dt``."""
    out = np.array(x, dtype=float, copy=True)
    th = x[:, 2]
    small = np.abs(omega) < 1e-9
    w = np.where(small, 1.0, omega)
    dx = np.where(small, v * dt * np.cos(th), v / w * (np.sin(th + omega * dt) - np.sin(th)))
    dy = np.where(small, v * dt * np.sin(th), -v / w * (np.cos(th + omega * dt) - np.cos(th)))
    out[:, 0] += dx
    out[:, 1] += dy
    out[:, 2] += omega * dt
    return out
