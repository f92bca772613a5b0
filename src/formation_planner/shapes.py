"""Named formation shapes and the assignment of robots to formation slots.

Entry points
------------
:func:`shape_offsets`
    Slot positions of a named shape in the formation frame (x forward, y left), centred on their mean.
:func:`formation_slots`
    The same slots placed in the world at a centre and heading.
:func:`assign_slots`
    The robot-to-slot assignment that minimises the total squared travel (Hungarian method,
    :func:`min_cost_assignment`, in numpy: no ``scipy.optimize`` in the planner's process).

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


def min_cost_assignment(cost: ArrayLike) -> NDArray[np.int64]:
    """The assignment of rows to columns of the square matrix ``cost`` with the least total cost.

    The Hungarian method with row and column potentials (shortest augmenting paths), O(n^3), in numpy.
    It replaces ``scipy.optimize.linear_sum_assignment``, so that no goal has to import
    ``scipy.optimize`` (0.6-2.5 s on a loaded base station: the first ``shape`` goal froze the planner
    node while it did) and the planner's process carries no second copy of HiGHS.

    Returns
    -------
    ndarray of int, shape (n,)
        ``result[i]`` is the column of row ``i``.

    Raises
    ------
    ScenarioError
        For a matrix that is not square or holds NaN or infinite costs.
    """
    c = np.asarray(cost, dtype=float)
    if c.ndim != 2 or c.shape[0] != c.shape[1]:
        raise ScenarioError(f"an assignment needs a square cost matrix, got shape {c.shape}")
    if not np.all(np.isfinite(c)):
        raise ScenarioError("an assignment needs finite costs (positions too far apart?)")
    n = c.shape[0]
    u = np.zeros(n + 1)  # row potentials (1-based; 0 is the augmenting start)
    v = np.zeros(n + 1)  # column potentials
    owner = np.zeros(n + 1, dtype=np.int64)  # owner[j]: row assigned to column j (0: none)
    way = np.zeros(n + 1, dtype=np.int64)
    for i in range(1, n + 1):
        owner[0] = i
        j0 = 0
        minv = np.full(n + 1, np.inf)
        used = np.zeros(n + 1, dtype=bool)
        while True:
            used[j0] = True
            i0 = owner[j0]
            free = ~used[1:]
            reduced = c[i0 - 1] - u[i0] - v[1:]
            better = free & (reduced < minv[1:])
            minv[1:][better] = reduced[better]
            way[1:][better] = j0
            masked = np.where(free, minv[1:], np.inf)
            j1 = int(np.argmin(masked)) + 1
            delta = masked[j1 - 1]
            u[owner[used]] += delta
            v[used] -= delta
            minv[1:][free] -= delta
            j0 = j1
            if owner[j0] == 0:
                break
        while j0:  # augment along the path
            j1 = int(way[j0])
            owner[j0] = owner[j1]
            j0 = j1
    out = np.empty(n, dtype=np.int64)
    out[owner[1:] - 1] = np.arange(n)
    return out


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
    p = np.asarray(positions, dtype=float)
    q = np.asarray(slots, dtype=float)
    if p.shape != q.shape or p.ndim != 2 or p.shape[1] != 2:
        raise ScenarioError(f"positions {p.shape} and slots {q.shape} must both have shape (n, 2)")
    if lengths is None:
        with np.errstate(over="ignore", invalid="ignore"):
            cost = np.sum((p[:, None, :] - q[None, :, :]) ** 2, axis=2)
    else:
        L = np.asarray(lengths, dtype=float)
        if L.shape != (len(p), len(q)):
            raise ScenarioError(f"lengths must have shape ({len(p)}, {len(q)}), got {L.shape}")
        finite = L[np.isfinite(L)]
        big = 1e3 * (1.0 + float(finite.max()) if finite.size else 1.0) ** 2
        cost = np.where(np.isfinite(L), L * L, big)  # an unreachable slot only as a last resort
    return min_cost_assignment(cost)
