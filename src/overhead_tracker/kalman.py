"""A constant-velocity Kalman filter for a point on the floor (pure numpy).

Model (per axis, state ``[p, v]``; the two axes are independent and share the matrices)::

    p_{k+1} = p_k + dt v_k + dt^2 / 2 a_k,    v_{k+1} = v_k + dt a_k,    a_k ~ N(0, sigma_a^2)
    z_k = p_k + n_k,                                                     n_k ~ N(0, sigma_z^2)

so ``F = [[1, dt], [0, 1]]``, ``Q = sigma_a^2 [[dt^4/4, dt^3/2], [dt^3/2, dt^2]]`` (a piecewise-constant
white acceleration, Bar-Shalom, *Estimation with Applications to Tracking and Navigation*, 6.3.3) and
``H = [1, 0]``, ``R = sigma_z^2``. The first measurement sets the position (variance ``sigma_z^2``)
and a zero velocity of variance ``sigma_v0^2``; from then on :meth:`ConstantVelocityFilter.update`
predicts to the measurement's time and corrects. After two measurements ``dt`` apart the velocity is
``(z1 - z0) / dt * s / (s + 2 sigma_z^2)`` with ``s = sigma_v0^2 dt^2`` (plus the acceleration term):
a noiseless motion is followed at once, a noisy one is trusted as the noise allows.

Entry point: :class:`ConstantVelocityFilter`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def transition(dt: float) -> FloatArray:
    """``F`` of one axis over ``dt`` (s)."""
    return np.array([[1.0, dt], [0.0, 1.0]])


def process_noise(dt: float, sigma_a: float) -> FloatArray:
    """``Q`` of one axis over ``dt`` (s) for an acceleration noise ``sigma_a`` (m/s^2)."""
    return sigma_a**2 * np.array([[dt**4 / 4.0, dt**3 / 2.0], [dt**3 / 2.0, dt**2]])


class ConstantVelocityFilter:
    """Position and velocity of a point on the floor from noisy positions (see the module docstring).

    Parameters
    ----------
    sigma_a : float
        Acceleration noise, m/s^2.
    sigma_z : float
        Position measurement noise, m.
    sigma_v0 : float
        Velocity uncertainty before the second measurement, m/s.
    """

    def __init__(self, sigma_a: float, sigma_z: float, sigma_v0: float) -> None:
        if not (sigma_a > 0 and sigma_z > 0 and sigma_v0 > 0):
            raise ValueError(f"noise levels must be > 0, got {sigma_a}, {sigma_z}, {sigma_v0}")
        self.sigma_a = float(sigma_a)
        self.sigma_z = float(sigma_z)
        self.sigma_v0 = float(sigma_v0)
        self.t: float | None = None
        self.x = np.zeros((2, 2))  # rows: axis (x, y); columns: (position, velocity)
        self.P = np.zeros((2, 2))  # the same covariance for both axes
        self.updates = 0

    @property
    def position(self) -> FloatArray:
        """Estimated position (2,), m, at :attr:`t`."""
        return np.asarray(self.x[:, 0].copy())

    @property
    def velocity(self) -> FloatArray:
        """Estimated velocity (2,), m/s."""
        return np.asarray(self.x[:, 1].copy())

    def predicted(self, t: float) -> FloatArray:
        """The position extrapolated to ``t`` (s) at the estimated velocity (the state is unchanged)."""
        assert self.t is not None
        return np.asarray(self.x[:, 0] + (t - self.t) * self.x[:, 1])

    def update(self, t: float, z: ArrayLike) -> None:
        """Take the position ``z`` (2,) measured at ``t`` (s; not before the last one)."""
        zz = np.asarray(z, dtype=float).reshape(2)
        if not np.all(np.isfinite(zz)) or not np.isfinite(t):
            raise ValueError(f"a measurement must be finite, got {zz.tolist()} at {t}")
        if self.t is None:
            self.x = np.column_stack([zz, np.zeros(2)])
            self.P = np.diag([self.sigma_z**2, self.sigma_v0**2])
            self.t = float(t)
            self.updates = 1
            return
        dt = float(t) - self.t
        if dt < 0:
            raise ValueError(f"measurement at {t} s is older than the last one ({self.t} s)")
        F = transition(dt)
        x = self.x @ F.T  # predict both axes: x_axis <- F x_axis
        P = F @ self.P @ F.T + process_noise(dt, self.sigma_a)
        S = P[0, 0] + self.sigma_z**2
        K = P[:, 0] / S  # (2,): the gain of one axis
        innov = zz - x[:, 0]
        self.x = x + innov[:, None] * K[None, :]
        I_KH = np.eye(2) - np.outer(K, [1.0, 0.0])
        self.P = I_KH @ P @ I_KH.T + self.sigma_z**2 * np.outer(K, K)  # Joseph form: stays symmetric
        self.t = float(t)
        self.updates += 1
