"""Shared test set-up: headless plotting, and DDS isolation for any test that starts ROS nodes."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")
# One DDS domain per test session (pid-derived), discovery on this host only, so that concurrent
# test runs and stray nodes elsewhere cannot cross-talk.
os.environ.setdefault("ROS_DOMAIN_ID", str(5 + os.getpid() % 90))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


# -- an independent judge of closed-loop runs ----------------------------------------------------------
# Reach and safety recomputed from the raw states with geometry written here (not the planner's or the
# simulator's own figures): each robot moves on a straight line between samples, sampled every 5 mm.

from dataclasses import dataclass

import numpy as np
import pytest


@dataclass(frozen=True)
class Judged:
    reached: bool  # every robot within the tolerance of its goal at the last sample
    final_error_m: float  # the largest distance of a robot from its goal at the last sample
    min_clearance_m: float  # smallest body-to-obstacle distance (negative: inside), inf without obstacles
    min_pair_m: float  # smallest centre distance between two robots at common instants
    d_min_m: float

    @property
    def safe(self) -> bool:
        """The acceptance checks' rule: no body more than 5 mm inside an obstacle, no pair closer than
        ``d_min`` - 10 mm."""
        return self.min_clearance_m >= -0.005 and self.min_pair_m >= self.d_min_m - 0.010


def _polygon_signed_distance(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Signed distance of points (n, 2) to a convex polygon given by its vertices (negative inside)."""
    v = np.asarray(vertices, dtype=float)
    c = v.mean(axis=0)
    ang = np.arctan2(v[:, 1] - c[1], v[:, 0] - c[0])
    v = v[np.argsort(ang)]  # counter-clockwise
    a, b = v, np.roll(v, -1, axis=0)
    e = b - a  # (m, 2)
    rel = points[:, None, :] - a[None, :, :]  # (n, m, 2)
    t = np.clip(np.einsum("nmk,mk->nm", rel, e) / np.einsum("mk,mk->m", e, e), 0.0, 1.0)
    closest = a[None] + t[..., None] * e[None]
    dist = np.linalg.norm(points[:, None, :] - closest, axis=2).min(axis=1)
    cross = e[None, :, 0] * rel[..., 1] - e[None, :, 1] * rel[..., 0]  # > 0: left of the edge (inside)
    inside = np.all(cross > 0.0, axis=1)
    return np.where(inside, -dist, dist)


def independent_judge(scenario, times, states, goal_tol: float = 0.05) -> Judged:
    """Judge a run of ``scenario`` from ``times`` (T,) and ``states`` (robots, T, 3+) alone (static
    obstacles: the scenario's polygons at time 0)."""
    times = np.asarray(times, dtype=float)
    xy = np.asarray(states, dtype=float)[:, :, :2]
    goals = np.array([r.goal for r in scenario.robots], dtype=float)
    final = np.linalg.norm(xy[:, -1] - goals, axis=1)
    step = max(float(np.max(np.linalg.norm(np.diff(xy, axis=1), axis=2), initial=0.0)), 1e-9)
    k = max(1, int(np.ceil(step / 0.005)))
    s = np.linspace(0.0, 1.0, k, endpoint=False)
    dense = (xy[:, :-1, None, :] + s[None, None, :, None] * np.diff(xy, axis=1)[:, :, None, :]).reshape(
        len(xy), -1, 2
    )
    dense = np.concatenate([dense, xy[:, -1:, :]], axis=1)  # (robots, M, 2), common instants
    clear = np.inf
    for r, robot in enumerate(scenario.robots):
        for o in scenario.obstacles:
            clear = min(clear, float(_polygon_signed_distance(dense[r], o.vertices).min()) - robot.radius)
    pair = np.inf
    for i in range(len(xy)):
        for j in range(i + 1, len(xy)):
            pair = min(pair, float(np.linalg.norm(dense[i] - dense[j], axis=1).min()))
    return Judged(bool(final.max() <= goal_tol), float(final.max()), clear, pair, float(scenario.d_min))


@pytest.fixture
def judge():
    """:func:`independent_judge`, for tests that judge a closed-loop run."""
    return independent_judge
