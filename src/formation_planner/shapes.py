"""Named formation shapes and the assignment of robots to formation slots.

Entry points
------------
:func:`shape_offsets`
    Slot positions of a named shape in the formation frame (x forward, y left), centred on their mean.
:func:`formation_slots`
    The same slots placed in the world at a centre and heading.
:func:`assign_slots`
    The robot-to-slot assignment that minimises the total squared travel (Hungarian method).

``spacing`` is the distance between neighbouring slots, in metres; ``heading`` the direction the
formation faces, in radians from the world x axis.
"""

from __future__ import annotations

import math
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .exceptions import ScenarioError

FloatArray = NDArray[np.float64]


class FormationShape(str, Enum):
    """Named formation shapes. ``line`` is abreast (side by side), ``column`` is single file."""

    LINE = "line"
    COLUMN = "column"
    TRIANGLE = "triangle"
    DIAMOND = "diamond"
    SQUARE = "square"
    V = "V"


def _centred(p: list[tuple[float, float]]) -> FloatArray:
    a = np.array(p, dtype=float)
    return np.asarray(a - a.mean(axis=0))


def shape_offsets(shape: FormationShape | str, n: int, spacing: float) -> FloatArray:
    """Slot offsets of ``shape`` for ``n`` robots, shape (n, 2), in the formation frame.

    The frame has x pointing in the formation's heading and y to its left; offsets are centred on their
    mean. Supported counts: ``line``, ``column`` and ``V`` any n >= 1; ``triangle`` the triangular
    numbers (3, 6, 10, ...; apex forward); ``square`` the perfect squares (4, 9, ...); ``diamond`` the
    perfect squares (a square grid turned by 45 degrees, one corner forward).

    Raises
    ------
    ScenarioError
        For an unknown shape, a count the shape does not support, or a non-positive spacing.
    """
    try:
        s = FormationShape(shape)
    except ValueError:
        raise ScenarioError(
            f"unknown formation shape {shape!r}; known shapes are {[m.value for m in FormationShape]}"
        ) from None
    if not (isinstance(n, int) and n >= 1):
        raise ScenarioError(f"formation needs at least one robot, got n={n!r}")
    if not (math.isfinite(spacing) and spacing > 0):
        raise ScenarioError(f"formation spacing must be a positive number of metres, got {spacing!r}")
    d = spacing
    pts: list[tuple[float, float]]
    if s is FormationShape.LINE:
        pts = [(0.0, d * ((n - 1) / 2 - i)) for i in range(n)]
    elif s is FormationShape.COLUMN:
        pts = [(-d * i, 0.0) for i in range(n)]
    elif s is FormationShape.V:
        pts = [(0.0, 0.0)]
        for i in range(1, n):
            k = (i + 1) // 2
            side = 1.0 if i % 2 == 1 else -1.0
            pts.append((-k * d * math.cos(math.pi / 4), side * k * d * math.sin(math.pi / 4)))
    elif s is FormationShape.TRIANGLE:
        rows = (math.isqrt(8 * n + 1) - 1) // 2
        if rows * (rows + 1) // 2 != n or n < 3:
            raise ScenarioError(f"a triangle formation needs 3, 6, 10, ... robots, got {n}")
        h = d * math.sqrt(3) / 2
        pts = [(-r * h, d * (r / 2 - c)) for r in range(rows) for c in range(r + 1)]
    else:
        k = math.isqrt(n)
        if k * k != n or n < 4:
            raise ScenarioError(f"a {s.value} formation needs 4, 9, 16, ... robots, got {n}")
        grid = [(d * (k - 1) / 2 - i * d, d * (k - 1) / 2 - j * d) for i in range(k) for j in range(k)]
        if s is FormationShape.DIAMOND:
            c = math.sqrt(0.5)
            grid = [(c * (x + y), c * (y - x)) for x, y in grid]
        pts = grid
    return _centred(pts)


def formation_slots(
    shape: FormationShape | str, n: int, spacing: float, centre: ArrayLike, heading: float
) -> FloatArray:
    """World positions (n, 2) of the slots of ``shape`` centred at ``centre`` facing ``heading`` (rad)."""
    c = np.asarray(centre, dtype=float).reshape(2)
    off = shape_offsets(shape, n, spacing)
    R = np.array([[math.cos(heading), -math.sin(heading)], [math.sin(heading), math.cos(heading)]])
    return np.asarray(c + off @ R.T)


def assign_slots(
    positions: ArrayLike, slots: ArrayLike, lengths: ArrayLike | None = None
) -> NDArray[np.int64]:
    """Index of the slot for each robot, minimising the total squared distance travelled.

    Parameters
    ----------
    positions : array_like, shape (n, 2)
        Current robot positions, metres.
    slots : array_like, shape (n, 2)
        Slot positions, metres.
    lengths : array_like, shape (n, n), optional
        Travel from robot ``i`` to slot ``j``, m (the obstacle-aware shortest-path lengths of
        :func:`formation_planner.guide.path_lengths`); default: the straight-line distance. An
        unreachable slot may be given as ``inf``.

    Returns
    -------
    ndarray of int, shape (n,)
        ``slots[result[i]]`` is robot ``i``'s slot.
    """
    from scipy.optimize import linear_sum_assignment

    p = np.asarray(positions, dtype=float)
    q = np.asarray(slots, dtype=float)
    if p.shape != q.shape or p.ndim != 2 or p.shape[1] != 2:
        raise ScenarioError(f"positions {p.shape} and slots {q.shape} must both have shape (n, 2)")
    if lengths is None:
        cost = np.sum((p[:, None, :] - q[None, :, :]) ** 2, axis=2)
    else:
        L = np.asarray(lengths, dtype=float)
        if L.shape != (len(p), len(q)):
            raise ScenarioError(f"lengths must have shape ({len(p)}, {len(q)}), got {L.shape}")
        finite = L[np.isfinite(L)]
        big = 1e3 * (1.0 + float(finite.max()) if finite.size else 1.0) ** 2
        cost = np.where(np.isfinite(L), L * L, big)  # an unreachable slot only as a last resort
    rows, cols = linear_sum_assignment(cost)
    out = np.empty(len(p), dtype=np.int64)
    out[rows] = cols
    return out
