"""Tracking error of a plan followed by the JetBot driver's controller: mean and covariance (pure).

The chance constraints of the CCILQ game (seed eq. 7-8) are tightened by a back-off computed from the
distribution of the pose at each plan sample. For the guarantee to describe the robots that run, that
distribution must be the one under the controller that actually runs: the driver's tracking law
(:func:`jetbot_driver.controller.tracking_command`) at the driver's control period, each command held
for one period (zero-order hold) by a unicycle that moves on exact arcs, with the process noise of
seed eq. 5 (``W`` per plan step). This module propagates its first two moments along a plan,
linearised about it.

Entry points
------------
:func:`tracking_moments`
    Mean and covariance of the pose error at every plan sample (:class:`TrackingMoments`).
:func:`tracking_covariance`
    Its covariance alone.
:func:`tracking_gain`
    Jacobian ``K`` of the tracking law with respect to the pose at the reference, ``du = -K dx``.
:func:`arc_jacobians`
    Jacobians ``Phi`` (pose) and ``Gamma`` (command) of exact unicycle motion under a held command.

Linearisation of the tracking law
---------------------------------
With the pose deviation ``dx = x - x_ref`` (world frame) and the reference heading ``theta``, the
robot-frame error of Kanayama's law is ``e_x = -(c dx + s dy)``, ``e_y = s dx - c dy``,
``e_theta = -dtheta`` to first order (``c, s = cos, sin theta``), so::

    dv     = -k_x (c dx + s dy)
    domega = -v_ref (k_y (-s dx + c dy) + k_theta dtheta)

i.e. ``K = [[k_x c, k_x s, 0], [-v_ref k_y s, v_ref k_y c, v_ref k_theta]]``. At rest
(``|v_ref| < v_rest``) the law stabilises a point with a dead band (``arrive_tolerance``): small
position errors get no correction (a zero row, and no speed), and the heading is corrected with
``k_alpha`` only while the plan turns (``|omega_ref| >= 1e-6``, the controller's threshold; otherwise
a dead band of ``heading_tolerance``). The errors stay inside those dead bands (millimetres and
milliradians against 10 mm and 50 mrad), where this is exact.

The mean: the plan's own inconsistency
--------------------------------------
A plan is not exactly a trajectory that the law at zero error drives: the reference is interpolated
linearly between samples, its step inputs are held per control period, and an Euler plan's heading
leads its chord by ``omega dt / 2`` (Kanayama's law then settles at a lateral offset of about
``k_theta / k_y * omega dt / 2``, 7.5 mm at 1 rad/s with the default gains and dt 0.1 s). The
*defect* of a period, where the nominal command takes the robot from the reference minus where the
reference goes, drives the expected error ``mu`` through the same closed loop.

Saturation
----------
The command is clipped to the limits. A plan that drives at ``v_max`` leaves the controller no room
to speed up, so the feedback acts on one side only and a lag is never made up. Per tick the
correction ``du ~ N(-K mu, K Sigma K^T)`` (per input) is passed through the clip: the mean of the
clipped Gaussian drives ``mu``, and the part of its variance that is not a gain on the error
(``Var(clip) - p^2 K Sigma K^T``, ``p = P(within the room)``, Bussgang) enters as noise. The gain
that propagates ``Sigma`` is ``max(0, 2 p - 1)`` times the row of ``K``: a correction that is
available on one side only (``p = 1/2``) counts as none, so at the limit the along-track error spreads
as an uncorrected random walk. That is conservative on purpose: the real one-sided process has less
spread but a heavier lagging tail than any Gaussian with its moments (Bussgang's gain ``p`` alone
gave 23 % less along-track spread than the real law after 4 s at ``v_max`` and violation rates up to
twice epsilon in the lagging direction; this rule gives 1.75 times the spread and rates at or below
epsilon). The speed clip's rescaling of ``omega`` (curvature kept) is not modelled. With
``saturation=False`` the limits are ignored.

Noise
-----
``W`` is the covariance per plan step ``dt`` (a Brownian increment: ``W tau / dt`` over a time
``tau``). By default it enters continuously, and over an interval it is evaluated at the interval's
midpoint (only the heading noise's lever arm, sub-millimetre, depends on where); with
``noise_step`` it enters in increments of that period after each tick (the simulator's integration
step, :func:`formation_planner.sim.add_process_noise`), each propagated over the rest of the period.

Timing
------
Control ticks are at ``j * control_period`` from the plan's start (the first at the plan's first
sample); the reference at a tick is the plan's pose interpolated linearly between samples
(:func:`jetbot_driver.controller.reference_at`) with the inputs of the step it lies in. A plan sample
between two ticks gets the moments propagated from the last tick over the part of the period. (A
driver whose ticks are not in phase with the plan holds a step's feedforward up to one period into
the next step: not modelled.)

Units: metres, radians, seconds. Arrays: ``...`` any leading batch shape (robots), N plan steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from jetbot_driver.controller import TrackingGains, VelocityLimits

from .exceptions import ProblemDefinitionError

FloatArray = NDArray[np.float64]

#: The tracking law's threshold on ``|omega_ref|`` below which a robot at rest is "not turning"
#: (:func:`jetbot_driver.controller.tracking_command`), rad/s.
_TURNING = 1e-6


def tracking_gain(
    theta: FloatArray, v_ref: FloatArray, omega_ref: FloatArray, gains: TrackingGains
) -> FloatArray:
    """Jacobian ``K`` (..., 2, 3) of the tracking law at a reference: ``(dv, domega) = -K dx``.

    Parameters
    ----------
    theta : ndarray, shape (...)
        Reference heading, rad.
    v_ref, omega_ref : ndarray, shape (...)
        Feedforward inputs, m/s and rad/s.
    gains : TrackingGains

    Returns
    -------
    ndarray, shape (..., 2, 3)
        Gains on the world-frame deviation ``(dx, dy, dtheta)``, without saturation.
    """
    th = np.asarray(theta, dtype=float)
    v = np.broadcast_to(np.asarray(v_ref, dtype=float), th.shape)
    w = np.broadcast_to(np.asarray(omega_ref, dtype=float), th.shape)
    c, s = np.cos(th), np.sin(th)
    moving = np.abs(v) >= gains.v_rest
    K = np.zeros((*th.shape, 2, 3))
    K[..., 0, 0] = np.where(moving, gains.k_x * c, 0.0)
    K[..., 0, 1] = np.where(moving, gains.k_x * s, 0.0)
    K[..., 1, 0] = np.where(moving, -v * gains.k_y * s, 0.0)
    K[..., 1, 1] = np.where(moving, v * gains.k_y * c, 0.0)
    turning = np.abs(w) >= _TURNING
    K[..., 1, 2] = np.where(moving, v * gains.k_theta, np.where(turning, gains.k_alpha, 0.0))
    return K


def _arc_terms(a: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``S = sin a / a``, ``C = (1 - cos a) / a`` and their derivatives, with series near ``a = 0``."""
    small = np.abs(a) < 1e-4
    b = np.where(small, 1.0, a)
    S = np.where(small, 1.0 - a * a / 6.0, np.sin(b) / b)
    C = np.where(small, a / 2.0 - a**3 / 24.0, (1.0 - np.cos(b)) / b)
    dS = np.where(small, -a / 3.0 + a**3 / 30.0, (b * np.cos(b) - np.sin(b)) / (b * b))
    dC = np.where(small, 0.5 - a * a / 8.0, (b * np.sin(b) - 1.0 + np.cos(b)) / (b * b))
    return S, C, dS, dC


def arc_jacobians(
    theta: FloatArray, v: FloatArray, omega: FloatArray, tau: FloatArray | float
) -> tuple[FloatArray, FloatArray]:
    """Jacobians of exact unicycle motion under a held command ``(v, omega)`` for a time ``tau``.

    The pose after ``tau`` from heading ``theta`` is ``p + v tau (c S - s C, s S + c C)``,
    ``theta + omega tau`` with ``a = omega tau``, ``S = sin a / a``, ``C = (1 - cos a) / a``.

    Returns
    -------
    Phi : ndarray, shape (..., 3, 3)
        With respect to the initial pose (identity but for the heading column: the displacement
        turned by 90 degrees).
    Gamma : ndarray, shape (..., 3, 2)
        With respect to ``(v, omega)``.
    """
    th = np.asarray(theta, dtype=float)
    shape = np.broadcast_shapes(th.shape, np.shape(v), np.shape(omega), np.shape(tau))
    th = np.broadcast_to(th, shape)
    vv = np.broadcast_to(np.asarray(v, dtype=float), shape)
    ww = np.broadcast_to(np.asarray(omega, dtype=float), shape)
    tt = np.broadcast_to(np.asarray(tau, dtype=float), shape)
    S, C, dS, dC = _arc_terms(ww * tt)
    c, s = np.cos(th), np.sin(th)
    ux = c * S - s * C  # displacement per unit v tau
    uy = s * S + c * C
    Phi = np.broadcast_to(np.eye(3), (*shape, 3, 3)).copy()
    Phi[..., 0, 2] = -vv * tt * uy
    Phi[..., 1, 2] = vv * tt * ux
    Gam = np.zeros((*shape, 3, 2))
    Gam[..., 0, 0] = tt * ux
    Gam[..., 1, 0] = tt * uy
    Gam[..., 0, 1] = vv * tt * tt * (c * dS - s * dC)
    Gam[..., 1, 1] = vv * tt * tt * (s * dS + c * dC)
    Gam[..., 2, 1] = tt
    return Phi, Gam


def _displacement(theta: FloatArray, v: FloatArray, omega: FloatArray, tau: FloatArray) -> FloatArray:
    """Displacement (..., 2) of exact unicycle motion from heading ``theta`` under ``(v, omega)``
    for ``tau``."""
    tt = np.asarray(tau, dtype=float)
    S, C, _, _ = _arc_terms(omega * tt)
    c, s = np.cos(theta), np.sin(theta)
    d = v * tt
    return np.stack([d * (c * S - s * C), d * (s * S + c * C)], axis=-1)


def _propagated(W: FloatArray, disp: FloatArray) -> FloatArray:
    """``Phi W Phi^T`` for ``Phi = I + u e_theta^T``, ``u = (-disp_y, disp_x, 0)``: a noise increment
    moved along the rest of an arc (only the heading's lever arm acts)."""
    u = np.zeros((*disp.shape[:-1], 3))
    u[..., 0] = -disp[..., 1]
    u[..., 1] = disp[..., 0]
    w3 = np.broadcast_to(W[..., :, 2], u.shape)
    return np.asarray(
        W + u[..., :, None] * w3[..., None, :] + w3[..., :, None] * u[..., None, :]
        + W[..., 2:3, 2:3] * (u[..., :, None] * u[..., None, :])
    )  # fmt: skip


def _noise_increment(
    theta: FloatArray,
    v: FloatArray,
    omega: FloatArray,
    tau: FloatArray,
    W: FloatArray,
    dt: float,
    noise_step: float | None,
) -> FloatArray:
    """Covariance (..., 3, 3) of the noise that entered during ``[0, tau]`` after a tick, at ``tau``.

    ``W`` (..., 3, 3) is per plan step ``dt``. Continuous (``noise_step`` None): ``W tau / dt``
    propagated from the interval's midpoint; else increments ``W h / dt`` at ``m h`` (m = 1, 2, ...,
    ``m h <= tau``), each propagated over the rest of the interval.
    """
    tau = np.asarray(tau, dtype=float)
    if noise_step is None:
        half = 0.5 * tau
        disp = _displacement(theta + omega * half, v, omega, half)
        return _propagated(W * (tau / dt)[..., None, None], disp)
    h = float(noise_step)
    m_max = math.floor(float(np.max(tau, initial=0.0)) / h + 1e-9)
    out = np.zeros((*tau.shape, 3, 3))
    Wh = W * (h / dt)
    for m in range(1, m_max + 1):
        t_in = m * h
        live = (t_in <= tau + 1e-9 * max(h, 1.0))[..., None, None]
        rest = np.maximum(tau - t_in, 0.0)
        disp = _displacement(theta + omega * t_in, v, omega, rest)
        out += np.where(live, _propagated(Wh, disp), 0.0)
    return out


_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)
#: Floor of a correction's standard deviation (m/s, rad/s): a deterministic correction at a limit is
#: then half available, as the limit of a vanishing spread.
_SD_FLOOR = 1e-12


@dataclass(frozen=True, eq=False)
class TrackingMoments:
    """Mean and covariance of the tracking error at the plan samples (:func:`tracking_moments`).

    Attributes
    ----------
    mean : ndarray, shape (..., N+1, 3)
        Expected deviation ``E[x(k dt)] - x_ref(k dt)`` (the deterministic part of the tracking
        error: the plan's own inconsistency with the arcs a unicycle drives, and what the limits let
        the controller correct), m and rad.
    cov : ndarray, shape (..., N+1, 3, 3)
        Covariance of ``x(k dt)``.
    """

    mean: FloatArray
    cov: FloatArray


def _reference(
    X: FloatArray, U: FloatArray, t: FloatArray, dt: float, gains: TrackingGains, limits: VelocityLimits
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """At times ``t`` (T,) within the plan: reference poses (..., T, 3) (interpolated as
    :func:`jetbot_driver.controller.reference_at` does), the feedforward ``v``, ``omega`` (..., T) and
    the nominal command (..., T, 2) of the law at zero error (at rest: no speed)."""
    N = U.shape[-2]
    k = np.minimum(np.floor(t / dt + 1e-9).astype(np.int64), N - 1)
    f = np.clip(t / dt - k, 0.0, 1.0)
    a, b = X[..., k, :], X[..., k + 1, :]
    ref = a + f[:, None] * (b - a)
    dth = (b[..., 2] - a[..., 2] + np.pi) % (2 * np.pi) - np.pi
    ref[..., 2] = a[..., 2] + f * dth
    v = U[..., k, 0]
    w = U[..., k, 1]
    moving = np.abs(v) >= gains.v_rest
    turning = np.abs(w) >= _TURNING
    u_nom = np.stack(
        [
            np.where(moving, np.clip(v, limits.v_min, limits.v_max), 0.0),
            np.where(moving | turning, np.clip(w, -limits.omega_max, limits.omega_max), 0.0),
        ],
        axis=-1,
    )
    return ref, v, w, u_nom


def _defect(start: FloatArray, u: FloatArray, tau: FloatArray | float, target: FloatArray) -> FloatArray:
    """Where the nominal command ``u`` (..., 2) takes the robot from the reference ``start`` (..., 3)
    in ``tau`` (exact arc), minus the reference ``target`` (..., 3) then (heading wrapped)."""
    tt = np.broadcast_to(np.asarray(tau, dtype=float), start.shape[:-1])
    d = -target.copy()
    d[..., :2] += start[..., :2] + _displacement(start[..., 2], u[..., 0], u[..., 1], tt)
    d[..., 2] += start[..., 2] + u[..., 1] * tt
    d[..., 2] = (d[..., 2] + np.pi) % (2 * np.pi) - np.pi
    return d


#: The 6 unique entries (row, column) of a symmetric 3x3 matrix.
_IU = np.array([0, 0, 0, 1, 1, 2])
_JU = np.array([0, 1, 2, 1, 2, 2])


def _propagate_scalar(
    K0: FloatArray,
    Phi: FloatArray,
    Gam: FloatArray,
    Q: FloatArray,
    d: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    saturation: bool,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The tick recursion of :func:`tracking_moments`, robot by robot in plain floats.

    Returns ``Sigma`` (..., J+1, 3, 3), ``mu`` (..., J+1, 3), the covariance's gains ``G_j K_j``
    (..., J, 2, 3) and the expected corrections ``E[du_j]`` (..., J, 2). The recursion is sequential
    and its matrices are 3 x 3 with known zeros: written out in floats it is several times faster
    than the same in numpy on such small arrays, which is what makes the model cheap enough for a
    real-time replan.
    """
    lead = K0.shape[:-3]
    J = K0.shape[-3]
    B = int(np.prod(lead, dtype=np.int64))
    # per robot and tick: K (v row: a, b, 0; omega row: e, f, g), Phi (p02, p12), Gamma (5), Q (6),
    # d (3), rooms (lo_v, lo_w, hi_v, hi_w)
    Kf = K0.reshape(B, J, 6)[..., [0, 1, 3, 4, 5]]
    Pf = Phi.reshape(B, J, 9)[..., [2, 5]]
    Gf = Gam.reshape(B, J, 6)[..., [0, 2, 1, 3, 5]]
    Qf = Q.reshape(B, J, 3, 3)[..., _IU, _JU]
    rows = np.concatenate(
        [Kf, Pf, Gf, Qf, d.reshape(B, J, 3), lo.reshape(B, J, 2), hi.reshape(B, J, 2)], axis=-1
    ).tolist()
    Zs = np.zeros((B, J + 1, 9))
    Ke = np.zeros((B, J, 2))
    Ec = np.zeros((B, J, 2))
    sqrt, erf, exp = math.sqrt, math.erf, math.exp
    r2 = 1.0 / math.sqrt(2.0)
    c2p = _INV_SQRT_2PI
    floor2 = _SD_FLOOR**2
    for b in range(B):
        m0 = m1 = m2 = 0.0
        s00 = s01 = s02 = s11 = s12 = s22 = 0.0
        zb: list[tuple[float, ...]] = [(0.0,) * 9]
        pe: list[tuple[float, float, float, float]] = []
        for row in rows[b]:
            (ka, kb, ke, kf, kg, p02, p12, g00, g10, g01, g11, g21,
             q00, q01, q02, q11, q12, q22, d0, d1, d2, lv, lw, hv, hw) = row  # fmt: skip
            mv = -(ka * m0 + kb * m1)
            mw = -(ke * m0 + kf * m1 + kg * m2)
            pv = pw = 1.0
            ev, ew = mv, mw
            rv = rw = 0.0  # variance of the clipped corrections beyond p^2 var (uncorrelated with e)
            if saturation:
                var = ka * ka * s00 + 2.0 * ka * kb * s01 + kb * kb * s11
                sd = sqrt(var if var > floor2 else floor2)
                if not (hv - mv > 8.0 * sd and mv - lv > 8.0 * sd):
                    al = (lv - mv) / sd
                    be = (hv - mv) / sd
                    ca = 0.5 * (1.0 + erf(al * r2))
                    cb = 0.5 * (1.0 + erf(be * r2))
                    fa = c2p * exp(-0.5 * al * al)
                    fb = c2p * exp(-0.5 * be * be)
                    pv = cb - ca
                    ev = lv * ca + hv * (1.0 - cb) + mv * pv + sd * (fa - fb)
                    e2 = (
                        lv * lv * ca
                        + hv * hv * (1.0 - cb)
                        + (mv * mv + var) * pv
                        + sd * ((lv + mv) * fa - (hv + mv) * fb)
                    )
                    rv = max(e2 - ev * ev - pv * pv * var, 0.0)
                var = (
                    ke * ke * s00 + kf * kf * s11 + kg * kg * s22
                    + 2.0 * (ke * kf * s01 + ke * kg * s02 + kf * kg * s12)
                )  # fmt: skip
                sd = sqrt(var if var > floor2 else floor2)
                if not (hw - mw > 8.0 * sd and mw - lw > 8.0 * sd):
                    al = (lw - mw) / sd
                    be = (hw - mw) / sd
                    ca = 0.5 * (1.0 + erf(al * r2))
                    cb = 0.5 * (1.0 + erf(be * r2))
                    fa = c2p * exp(-0.5 * al * al)
                    fb = c2p * exp(-0.5 * be * be)
                    pw = cb - ca
                    ew = lw * ca + hw * (1.0 - cb) + mw * pw + sd * (fa - fb)
                    e2 = (
                        lw * lw * ca
                        + hw * hw * (1.0 - cb)
                        + (mw * mw + var) * pw
                        + sd * ((lw + mw) * fa - (hw + mw) * fb)
                    )
                    rw = max(e2 - ew * ew - pw * pw * var, 0.0)
            # F = Phi - Gamma diag(q) K  (Phi = I + the heading column; Gamma[2, 0] = 0), with the
            # covariance's gains q: a correction that is possible on one side only counts as none
            qv = 2.0 * pv - 1.0 if pv > 0.5 else 0.0
            qw = 2.0 * pw - 1.0 if pw > 0.5 else 0.0
            pe.append((qv, qw, ev, ew))
            av, bv = qv * ka, qv * kb
            ew_, fw, gw = qw * ke, qw * kf, qw * kg
            f00 = 1.0 - g00 * av - g01 * ew_
            f01 = -g00 * bv - g01 * fw
            f02 = p02 - g01 * gw
            f10 = -g10 * av - g11 * ew_
            f11 = 1.0 - g10 * bv - g11 * fw
            f12 = p12 - g11 * gw
            f20 = -g21 * ew_
            f21 = -g21 * fw
            f22 = 1.0 - g21 * gw
            # mean: Phi mu + Gamma E + d
            m0, m1, m2 = (
                m0 + p02 * m2 + g00 * ev + g01 * ew + d0,
                m1 + p12 * m2 + g10 * ev + g11 * ew + d1,
                m2 + g21 * ew + d2,
            )
            # covariance: F S F^T + Q
            t00 = f00 * s00 + f01 * s01 + f02 * s02
            t01 = f00 * s01 + f01 * s11 + f02 * s12
            t02 = f00 * s02 + f01 * s12 + f02 * s22
            t10 = f10 * s00 + f11 * s01 + f12 * s02
            t11 = f10 * s01 + f11 * s11 + f12 * s12
            t12 = f10 * s02 + f11 * s12 + f12 * s22
            t20 = f20 * s00 + f21 * s01 + f22 * s02
            t21 = f20 * s01 + f21 * s11 + f22 * s12
            t22 = f20 * s02 + f21 * s12 + f22 * s22
            s00 = t00 * f00 + t01 * f01 + t02 * f02 + q00
            s01 = t00 * f10 + t01 * f11 + t02 * f12 + q01
            s02 = t00 * f20 + t01 * f21 + t02 * f22 + q02
            s11 = t10 * f10 + t11 * f11 + t12 * f12 + q11
            s12 = t10 * f20 + t11 * f21 + t12 * f22 + q12
            s22 = t20 * f20 + t21 * f21 + t22 * f22 + q22
            if rv > 0.0:  # Gamma_v rv Gamma_v^T (Gamma_v = (g00, g10, 0))
                s00 += g00 * g00 * rv
                s01 += g00 * g10 * rv
                s11 += g10 * g10 * rv
            if rw > 0.0:  # Gamma_w rw Gamma_w^T
                s00 += g01 * g01 * rw
                s01 += g01 * g11 * rw
                s02 += g01 * g21 * rw
                s11 += g11 * g11 * rw
                s12 += g11 * g21 * rw
                s22 += g21 * g21 * rw
            zb.append((m0, m1, m2, s00, s01, s02, s11, s12, s22))
        Zs[b] = zb
        pa = np.asarray(pe)
        Ke[b], Ec[b] = pa[:, :2], pa[:, 2:]
    Sig = np.empty((B, J + 1, 3, 3))
    Sig[..., _IU, _JU] = Zs[..., 3:]
    Sig[..., _JU, _IU] = Zs[..., 3:]
    Keff = K0.reshape(B, J, 2, 3) * Ke[..., None]

    def back(a: FloatArray) -> FloatArray:
        return a.reshape(*lead, *a.shape[1:])

    return back(Sig), back(Zs[..., :3]), back(Keff), back(Ec)


def tracking_moments(
    states: FloatArray,
    inputs: FloatArray,
    dt: float,
    noise: FloatArray,
    gains: TrackingGains,
    limits: VelocityLimits,
    control_period: float,
    noise_step: float | None = None,
    saturation: bool = True,
) -> TrackingMoments:
    """Mean and covariance of the pose error at every plan sample when the driver's tracking law
    follows the plan (see the module notes).

    Per control period ``j`` (tick at ``t_j = j control_period``, reference ``r_j``, nominal command
    ``u_j``, law ``K_j``, exact-arc Jacobians ``Phi_j``, ``Gamma_j``)::

        du_j       = sat(-K_j (mu_j + e)),  e ~ N(0, Sigma_j)     (sat: the room the limits leave)
        mu_{j+1}    = Phi_j mu_j + Gamma_j E[du_j] + d_j,  d_j = arc(r_j, u_j) - r_{j+1}
        Sigma_{j+1} = F_j Sigma_j F_j^T + Gamma_j V_j Gamma_j^T + Q_j,  F_j = Phi_j - Gamma_j G_j K_j

    with ``G_j = max(0, 2 P_j - 1)`` and ``V_j`` from the saturation (module notes; ``G_j = I``,
    ``V_j = 0`` and ``E[du_j] = -K_j mu_j`` with ``saturation=False``) and ``Q_j`` the noise of the
    period. ``mu_0 = 0``, ``Sigma_0 = 0``.

    Parameters
    ----------
    states : ndarray, shape (..., N+1, 3)
        Planned poses at ``k dt``, m and rad.
    inputs : ndarray, shape (..., N, 2)
        Planned ``(v, omega)`` of each step (the controller's feedforward), m/s and rad/s.
    dt : float
        Plan step, s.
    noise : ndarray, shape (..., 3, 3) or (3, 3)
        Process-noise covariance ``W`` per plan step (seed eq. 5), m^2 and rad^2.
    gains : TrackingGains
        The driver's tracking gains.
    limits : VelocityLimits
        The driver's command limits.
    control_period : float
        The driver's control period (``1 / control_rate_hz``), s.
    noise_step : float, optional
        Period of the noise increments after each tick, s (default: continuous noise).
    saturation : bool
        Model the command limits (see the module notes); False ignores them.

    Returns
    -------
    TrackingMoments
        ``mean`` (..., N+1, 3) and ``cov`` (..., N+1, 3, 3) of ``x(k dt) - x_ref(k dt)``.

    Raises
    ------
    ProblemDefinitionError
        On inconsistent shapes or a non-positive ``dt``, ``control_period`` or ``noise_step``.
    """
    X = np.asarray(states, dtype=float)
    U = np.asarray(inputs, dtype=float)
    if X.ndim < 2 or X.shape[-1] != 3 or U.ndim != X.ndim or U.shape[-1] != 2 or U.shape[:-2] != X.shape[:-2]:
        raise ProblemDefinitionError(
            f"tracking_moments: states must be (..., N+1, 3) and inputs (..., N, 2) with the same "
            f"leading shape, got {X.shape} and {U.shape}"
        )
    N = U.shape[-2]
    if X.shape[-2] != N + 1 or N < 1:
        raise ProblemDefinitionError(
            f"tracking_moments: states need N+1 = {N + 1} samples for {N} inputs, got {X.shape}"
        )
    if not (dt > 0 and control_period > 0 and (noise_step is None or noise_step > 0)):
        raise ProblemDefinitionError(
            f"tracking_moments needs dt, control_period (and noise_step) > 0, got {dt}, "
            f"{control_period}, {noise_step}"
        )
    if np.shape(noise)[-2:] != (3, 3):
        raise ProblemDefinitionError(f"tracking_moments: noise must be (..., 3, 3), got {np.shape(noise)}")
    lead = X.shape[:-2]
    W = np.broadcast_to(np.asarray(noise, dtype=float), (*lead, 3, 3))[..., None, :, :]
    Tc = float(control_period)
    T = N * dt
    J = max(1, math.ceil(T / Tc - 1e-9))  # ticks at j Tc < T
    tj = Tc * np.arange(J + 1)
    # references at the ticks and at the end (a tick at or past T sees the plan's last pose)
    ref, v, w, u_nom = _reference(X, U, np.minimum(tj, T), dt, gains, limits)  # (..., J+1, ...)
    th = ref[..., :J, 2]
    vj, wj, uj = v[..., :J], w[..., :J], u_nom[..., :J, :]
    K0 = tracking_gain(th, vj, wj, gains)  # (..., J, 2, 3)
    lo = np.array([limits.v_min, -limits.omega_max]) - uj  # (..., J, 2): room of the corrections
    hi = np.array([limits.v_max, limits.omega_max]) - uj
    Phi, Gam = arc_jacobians(th, uj[..., 0], uj[..., 1], Tc)
    Q = _noise_increment(th, uj[..., 0], uj[..., 1], np.full(th.shape, Tc), W, dt, noise_step)
    d = _defect(ref[..., :J, :], uj, Tc, ref[..., 1:, :])  # (..., J, 3): the plan's own inconsistency
    Sig, Mu, Keff, Ecorr = _propagate_scalar(K0, Phi, Gam, Q, d, lo, hi, saturation)
    # plan samples k = 1..N: the last tick at or before k dt and the time since it
    tk = dt * np.arange(1, N + 1)
    jk = np.minimum(np.floor(tk / Tc + 1e-9).astype(np.int64), J)
    tau = tk - Tc * jk
    cov = np.empty((*lead, N + 1, 3, 3))
    mean = np.empty((*lead, N + 1, 3))
    cov[..., 0, :, :] = Sig[..., 0, :, :]
    mean[..., 0, :] = Mu[..., 0, :]
    cov[..., 1:, :, :] = Sig[..., jk, :, :]
    mean[..., 1:, :] = Mu[..., jk, :]
    partial = np.nonzero(tau > 1e-9 * max(Tc, 1.0))[0]
    if len(partial):  # a sample between two ticks: propagate from the last tick over the rest
        jp = jk[partial]  # < J
        tp = np.broadcast_to(tau[partial], th[..., jp].shape)
        Pp, Gp = arc_jacobians(th[..., jp], uj[..., jp, 0], uj[..., jp, 1], tp)
        Fp = Pp - Gp @ Keff[..., jp, :, :]
        Qp = _noise_increment(th[..., jp], uj[..., jp, 0], uj[..., jp, 1], tp, W, dt, noise_step)
        cov[..., 1 + partial, :, :] = Fp @ Sig[..., jp, :, :] @ np.swapaxes(Fp, -1, -2) + Qp
        dp = _defect(ref[..., jp, :], uj[..., jp, :], tp, X[..., 1 + partial, :])
        mean[..., 1 + partial, :] = (
            np.einsum("...ri,...i->...r", Pp, Mu[..., jp, :])
            + np.einsum("...ri,...i->...r", Gp, Ecorr[..., jp, :])
            + dp
        )
    return TrackingMoments(mean=mean, cov=cov)


def tracking_covariance(
    states: FloatArray,
    inputs: FloatArray,
    dt: float,
    noise: FloatArray,
    gains: TrackingGains,
    limits: VelocityLimits,
    control_period: float,
    noise_step: float | None = None,
    saturation: bool = True,
) -> FloatArray:
    """The covariance (..., N+1, 3, 3) of :func:`tracking_moments` (same parameters)."""
    return tracking_moments(
        states, inputs, dt, noise, gains, limits, control_period, noise_step, saturation
    ).cov
