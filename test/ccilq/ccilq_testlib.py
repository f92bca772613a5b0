"""Helpers of the CCILQ tests: small problems built directly as arrays."""

from __future__ import annotations

import numpy as np

from formation_planner.ccilq import CcilqProblem
from formation_planner.geometry import ConvexPolygon

BOX = ConvexPolygon.from_vertices([[0.6, -0.3], [1.0, -0.3], [1.0, 0.3], [0.6, 0.3]])


def make_problem(
    x0: np.ndarray,
    goals: np.ndarray,
    N: int = 30,
    obstacles: tuple[ConvexPolygon, ...] = (),
    clearance: float = 0.1,
    d: float = 0.2,
    dt: float = 0.1,
    **kw: object,
) -> CcilqProblem:
    """Robots going straight for their goals, nominal at rest."""
    R = len(x0)
    n_obs = len(obstacles)
    targets = np.repeat(goals[:, None, :], N, axis=1)
    base = dict(
        dt=dt,
        x0=x0,
        initial_inputs=np.zeros((R, N, 2)),
        goal_targets=targets,
        reference=targets.copy(),
        leader=0,
        offsets=np.zeros((R, 2)),
        followers=np.zeros(R, dtype=bool),
        weights=(0.35, 0.45, 0.1, 0.1),
        v_min=0.0,
        v_max=0.3,
        omega_max=2.0,
        pos_lo=np.full((R, 2), -5.0),
        pos_hi=np.full((R, 2), 5.0),
        obstacles=obstacles,
        obstacle_clearance=np.full((R, n_obs, N), clearance),
        obstacle_soft=np.full((R, n_obs, N), clearance),
        pair_distance=np.full((R, R, N), d),
        pair_soft=np.full((R, R, N), d),
        noise=np.repeat(np.diag([1e-6, 1e-6, 4e-6])[None], R, axis=0),
        epsilon=0.05,
        delta=0.05,
    )
    base.update(kw)
    return CcilqProblem(**base)  # type: ignore[arg-type]
