"""Pure planar geometry helpers: numbers in, numpy arrays out (no OpenCV state, no ROS).

Entry points
------------
:func:`fit_square`
    Centre, heading, scale and residual of a square marker from its four corners measured on its plane.
:func:`wrap_angle`, :func:`angle_difference`
    Angles into ``(-pi, pi]``.
:func:`pose_to_marker_corners`
    World corners of a robot marker at pose ``(x, y, theta)`` and a height.
:func:`apply_homography`
    Map 2-D points through a 3x3 homography.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .config import marker_corners_local


def wrap_angle(a: float | ArrayLike) -> NDArray[np.float64]:
    """Angles wrapped into ``(-pi, pi]``, rad (same shape as ``a``)."""
    x = np.asarray(a, dtype=np.float64)
    w = np.mod(x + math.pi, 2.0 * math.pi) - math.pi
    return np.asarray(np.where(w == -math.pi, math.pi, w))


def angle_difference(a: float | ArrayLike, b: float | ArrayLike) -> NDArray[np.float64]:
    """``a - b`` wrapped into ``(-pi, pi]``, rad."""
    return wrap_angle(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64))


def rotation_2d(theta_rad: float) -> NDArray[np.float64]:
    """2-D rotation matrix, shape (2, 2)."""
    c, s = math.cos(theta_rad), math.sin(theta_rad)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class SquareFit:
    """Least-squares fit of a square of known side to four measured corners.

    Attributes
    ----------
    center : ndarray, shape (2,), m
        Mean of the corners (the square's centre for a perspective-free measurement).
    theta_rad : float
        Direction of the square's x axis (left edge to right edge), rad in ``(-pi, pi]``.
    scale : float
        Measured size over nominal size (1 for a perfect measurement).
    residual_m : float
        RMS distance of the corners from the fitted square of nominal size, m.
    """

    center: NDArray[np.float64]
    theta_rad: float
    scale: float
    residual_m: float


def fit_square(corners_xy: ArrayLike, size_m: float) -> SquareFit:
    """Fit a square of side ``size_m`` to four corners on its plane (rigid Procrustes fit).

    Parameters
    ----------
    corners_xy : array_like, shape (4, 2), m
        Corners in ArUco order (top-left, top-right, bottom-right, bottom-left of the printed marker),
        expressed in the plane's x-y coordinates (z up).
    size_m : float
        Nominal side, m.

    Returns
    -------
    SquareFit
        The heading is the rotation that best maps the nominal corners onto the measured ones, which
        uses all four corners (for exact corners it equals the direction from the left-edge midpoint to
        the right-edge midpoint).
    """
    p = np.asarray(corners_xy, dtype=np.float64).reshape(4, 2)
    m = marker_corners_local(size_m)
    c = p.mean(axis=0)
    q = p - c
    num = float(np.sum(m[:, 0] * q[:, 1] - m[:, 1] * q[:, 0]))
    den = float(np.sum(m[:, 0] * q[:, 0] + m[:, 1] * q[:, 1]))
    theta = math.atan2(num, den)
    fitted = m @ rotation_2d(theta).T
    residual = float(np.sqrt(np.mean(np.sum((q - fitted) ** 2, axis=1))))
    scale = float(np.mean(np.linalg.norm(q, axis=1)) / (size_m / math.sqrt(2.0)))
    return SquareFit(c, float(wrap_angle(theta)), scale, residual)


def pose_to_marker_corners(
    x_m: float, y_m: float, theta_rad: float, size_m: float, height_m: float
) -> NDArray[np.float64]:
    """World corners of a flat marker at ``height_m``, centred at ``(x_m, y_m)``, x axis at ``theta_rad``.

    Returns
    -------
    ndarray, shape (4, 3), m
        ArUco order.
    """
    xy = marker_corners_local(size_m) @ rotation_2d(theta_rad).T + np.array([x_m, y_m])
    return np.column_stack([xy, np.full(4, float(height_m))])


def apply_homography(h: ArrayLike, points: ArrayLike) -> NDArray[np.float64]:
    """Map 2-D points through a homography.

    Parameters
    ----------
    h : array_like, shape (3, 3)
    points : array_like, shape (N, 2)

    Returns
    -------
    ndarray, shape (N, 2)
    """
    hm = np.asarray(h, dtype=np.float64).reshape(3, 3)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    ph = np.column_stack([p, np.ones(len(p))]) @ hm.T
    return np.asarray(ph[:, :2] / ph[:, 2:3])
