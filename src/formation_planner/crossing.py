"""Random crossing scenarios: walls across the arena that robots can only pass through narrow passages.

Each draw (:func:`crossing_scenario`) lays one or two walls across the whole arena, from one edge to
the opposite one, each cut by 1-3 passages 0.35-0.6 m wide (:data:`PASSAGE_WIDTH_M`). A wall is a row
of axis-aligned boxes (0.15-0.4 m thick, so a passage is also a short corridor) whose end boxes are
flush with the arena's edges: the only way from one side to the other is through a passage. Then
3-6 robots (JetBots: radius 0.08 m, ``d_min`` 0.2 m) get starts with random headings and goals anywhere
in the arena, 0.32 m clear of every obstacle (so no start or goal lies in a passage) and 0.45 m from
every passage mouth, with at least two robots whose goal lies on another side of a wall than their
start. Speeds ``v_max`` are 0.2-0.35 m/s; the formation offsets are those of the goals.

Entry points
------------
:func:`crossing_scenario`
    One draw as a scenario mapping (the layout of a scenario YAML file), or None when the draw leaves
    no room.
:func:`crossing_scenarios`
    ``count`` valid scenarios (each loads with :func:`~formation_planner.scenario.scenario_from_dict`)
    from one seed, deterministic.
:func:`moving_scenario`, :func:`moving_scenarios`
    The moving-obstacle layout: 2-5 robots crossing the arena, 1-3 boxes or discs (0.1-0.4 m/s) timed
    to cross their straight ways.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .exceptions import ScenarioError
from .scenario import scenario_from_dict

#: Passage widths are drawn from this range, m (kept 5 mm inside it so that rounding cannot leave it).
PASSAGE_WIDTH_M = (0.35, 0.6)
#: Robot body radius and separation of the draws (the JetBot's), m.
RADIUS_M = 0.08
D_MIN_M = 0.2
#: Starts and goals keep this far from every obstacle (more than half the widest passage), m.
POINT_CLEARANCE_M = 0.32
#: ... and this far from the centre of every passage mouth, m.
MOUTH_CLEARANCE_M = 0.45
_MIN_BOX_M = 0.3  # shortest wall piece, m


def _r(v: float) -> float:
    return round(float(v), 3)


def _wall(
    rng: np.random.Generator, lo: float, hi: float, centre: float, vertical: bool
) -> tuple[list[list[list[float]]], list[tuple[float, float]]]:
    """Boxes of a wall across ``[lo, hi]`` (along y for a vertical wall at x = ``centre``, along x for a
    horizontal one) and the passage mouths' centres."""
    span = hi - lo
    k = int(rng.integers(1, 4))
    widths = [float(rng.uniform(PASSAGE_WIDTH_M[0] + 0.005, PASSAGE_WIDTH_M[1] - 0.005)) for _ in range(k)]
    while k > 1 and span - sum(widths) < _MIN_BOX_M * (k + 1):
        k -= 1
        widths.pop()
    rest = span - sum(widths) - _MIN_BOX_M * (k + 1)
    if rest < 0:
        return [], []
    parts = _MIN_BOX_M + rest * rng.dirichlet(np.ones(k + 1))
    # Boundaries along the wall, rounded once so that every gap is exactly the rounded difference.
    edges = [lo]
    for j in range(k):
        edges.append(edges[-1] + float(parts[j]))
        edges.append(edges[-1] + widths[j])
    edges = [_r(e) for e in edges] + [_r(hi)]
    boxes: list[list[list[float]]] = []
    mouths: list[tuple[float, float]] = []
    for j in range(k + 1):
        a, b = edges[2 * j], edges[2 * j + 1]
        half = _r(rng.uniform(0.15, 0.4) / 2)
        c0, c1 = _r(centre - half), _r(centre + half)
        if vertical:
            boxes.append([[c0, a], [c1, a], [c1, b], [c0, b]])
        else:
            boxes.append([[a, c0], [b, c0], [b, c1], [a, c1]])
    for j in range(k):
        mid = 0.5 * (edges[2 * j + 1] + edges[2 * j + 2])
        for side in (-1.0, 1.0):  # both mouths, on the faces of the thicker neighbour
            face = centre + side * 0.2
            mouths.append((face, mid) if vertical else (mid, face))
    return boxes, mouths


def _region(p: list[float], walls: list[tuple[bool, float]]) -> tuple[int, int]:
    """Which side of each wall a point is on, as (vertical walls to its left, horizontal below)."""
    return (
        sum(1 for v, c in walls if v and p[0] > c),
        sum(1 for v, c in walls if not v and p[1] > c),
    )


def _box_distance(p: list[float], box: list[list[float]]) -> float:
    xs = [q[0] for q in box]
    ys = [q[1] for q in box]
    dx = max(min(xs) - p[0], 0.0, p[0] - max(xs))
    dy = max(min(ys) - p[1], 0.0, p[1] - max(ys))
    return math.hypot(dx, dy) if (dx > 0 or dy > 0) else 0.0


def _point(
    rng: np.random.Generator,
    W: float,
    H: float,
    boxes: list[list[list[float]]],
    mouths: list[tuple[float, float]],
    taken: list[list[float]],
) -> list[float] | None:
    for _ in range(300):
        p = [_r(rng.uniform(-W + 0.25, W - 0.25)), _r(rng.uniform(-H + 0.25, H - 0.25))]
        if any(math.dist(p, q) < 0.35 for q in taken):
            continue
        if any(math.dist(p, m) < MOUTH_CLEARANCE_M for m in mouths):
            continue
        if all(_box_distance(p, b) >= POINT_CLEARANCE_M for b in boxes):
            return p
    return None


def crossing_scenario(rng: np.random.Generator, name: str) -> dict[str, Any] | None:
    """One crossing draw as a scenario mapping, or None when it leaves no room for the robots."""
    W, H = float(rng.uniform(2.0, 3.5)), float(rng.uniform(1.2, 1.8))  # half sizes, m
    walls: list[tuple[bool, float]] = []
    if rng.random() < 0.25:  # one horizontal wall
        walls.append((False, _r(rng.uniform(-H + 1.0, H - 1.0))))
    elif W >= 2.6 and rng.random() < 0.5:  # two vertical walls, at least 1.2 m apart and from the edges
        c1 = float(rng.uniform(-W + 1.2, W - 2.4))
        walls += [(True, _r(c1)), (True, _r(rng.uniform(c1 + 1.2, W - 1.2)))]
    else:
        walls.append((True, _r(rng.uniform(-W + 1.2, W - 1.2))))
    boxes: list[list[list[float]]] = []
    mouths: list[tuple[float, float]] = []
    for vertical, c in walls:
        b, m = _wall(rng, -H, H, c, True) if vertical else _wall(rng, -W, W, c, False)
        if not b:
            return None
        boxes += b
        mouths += m
    n = int(rng.integers(3, 7))
    starts: list[list[float]] = []
    for _ in range(n):
        p = _point(rng, W, H, boxes, mouths, starts)
        if p is None:
            return None
        starts.append(p)
    goals: list[list[float]] = []
    for _ in range(20):  # goals anywhere, with at least two robots crossing a wall
        goals = []
        for _ in range(n):
            q = _point(rng, W, H, boxes, mouths, goals)
            if q is None:
                return None
            goals.append(q)
        crossing = sum(_region(a, walls) != _region(b, walls) for a, b in zip(starts, goals, strict=True))
        if crossing >= 2:
            break
    else:
        return None
    robots = [
        {"id": f"r{j}", "radius": RADIUS_M, "start": [*a, _r(rng.uniform(-math.pi, math.pi))], "goal": b}
        for j, (a, b) in enumerate(zip(starts, goals, strict=True))
    ]
    walls_txt = ", ".join(f"{'x' if v else 'y'} = {c:.2f}" for v, c in walls)
    return {
        "name": name,
        "description": f"crossing: walls at {walls_txt}, {len(mouths) // 2} passages",
        "arena": {"x": [_r(-W), _r(W)], "y": [_r(-H), _r(H)]},
        "robots": robots,
        "obstacles": [{"vertices": b} for b in boxes],
        "formation": {"leader": "r0"},
        "weights": {"goal": 0.35, "smooth": 0.45, "ref": 0.1, "leader": 0.1},
        "limits": {"v_max": _r(rng.uniform(0.2, 0.35)), "omega_max": 2.0},
        "d_min": D_MIN_M,
    }


def crossing_scenarios(seed: int, count: int, prefix: str = "cross") -> list[dict[str, Any]]:
    """``count`` crossing scenarios drawn from ``seed`` (names ``{prefix}_{seed}_{draw}``), each valid.

    Raises
    ------
    ScenarioError
        When 50 draws per scenario did not give ``count`` valid ones.
    """
    rng = np.random.default_rng(seed)
    out: list[dict[str, Any]] = []
    draws = 0
    while len(out) < count:
        if draws >= 50 * max(count, 1):
            raise ScenarioError(
                f"only {len(out)} of {count} crossing scenarios in {draws} draws (seed {seed})"
            )
        data = crossing_scenario(rng, f"{prefix}_{seed}_{draws}")
        draws += 1
        if data is None:
            continue
        try:
            scenario_from_dict(data)
        except ScenarioError:
            continue
        out.append(data)
    return out


# --- moving obstacles crossing the robots' paths ---------------------------------------------------

#: Moving obstacles of a draw: speeds (m/s), box sides and disc radii (m).
MOVING_SPEED_MPS = (0.1, 0.4)
MOVING_BOX_M = (0.2, 0.45)
MOVING_DISC_M = (0.12, 0.3)
#: Starts and goals keep this far from every moving obstacle's whole track (its line), m beyond its
#: size: the obstacle crosses the robots' paths, not their parking places.
TRACK_CLEARANCE_M = 0.3


def _line_distance(p: list[float], a: np.ndarray, d: np.ndarray) -> float:
    """Distance from ``p`` to the infinite line through ``a`` along the unit direction ``d``."""
    q = np.asarray(p, dtype=float) - a
    return float(abs(q[0] * d[1] - q[1] * d[0]))


def moving_scenario(rng: np.random.Generator, name: str) -> dict[str, Any] | None:
    """One draw with 1-3 moving boxes or discs, each timed to cross a robot's straight way to its goal.

    2-5 robots start near the left edge facing roughly +x, with goals near the right edge. For each
    obstacle a robot and a point 30-70 % along its straight way are drawn; the obstacle moves at
    0.1-0.4 m/s in a direction 45-135 degrees off that way, placed so that it is at that point when
    the robot would be there at 85 % of ``v_max`` (plus 1 s to start): without avoidance they meet. Its
    whole track keeps ``TRACK_CLEARANCE_M`` beyond its size from every start and goal, so it crosses
    the ways, not the parking places. Returns None when the draw leaves no room.
    """
    W, H = float(rng.uniform(2.0, 3.5)), float(rng.uniform(1.2, 1.8))  # half sizes, m
    n = int(rng.integers(2, 6))
    v_max = _r(rng.uniform(0.2, 0.35))
    starts: list[list[float]] = []
    goals: list[list[float]] = []
    for _ in range(n):
        for _ in range(100):
            p = [_r(rng.uniform(-W + 0.3, -W + 1.0)), _r(rng.uniform(-H + 0.3, H - 0.3))]
            if all(math.dist(p, q) >= 0.35 for q in starts):
                starts.append(p)
                break
        else:
            return None
        for _ in range(100):
            q = [_r(rng.uniform(W - 1.0, W - 0.3)), _r(rng.uniform(-H + 0.3, H - 0.3))]
            if all(math.dist(q, g) >= 0.35 for g in goals):
                goals.append(q)
                break
        else:
            return None
    obstacles: list[dict[str, Any]] = []
    for _ in range(int(rng.integers(1, 4))):
        for _ in range(50):
            r = int(rng.integers(0, n))
            a, b = np.asarray(starts[r]), np.asarray(goals[r])
            way = b - a
            f = float(rng.uniform(0.3, 0.7))
            meet = a + f * way
            t_meet = f * float(np.linalg.norm(way)) / (0.85 * v_max) + 1.0
            ang = math.atan2(way[1], way[0]) + float(rng.choice([-1.0, 1.0])) * float(
                rng.uniform(math.pi / 4, 3 * math.pi / 4)
            )
            d = np.array([math.cos(ang), math.sin(ang)])
            speed = float(rng.uniform(*MOVING_SPEED_MPS))
            disc = bool(rng.random() < 0.5)
            size = float(rng.uniform(*(MOVING_DISC_M if disc else MOVING_BOX_M)))
            reach = size if disc else size / math.sqrt(2.0)  # half diagonal of a box
            if any(_line_distance(p, meet, d) < reach + TRACK_CLEARANCE_M + RADIUS_M for p in starts + goals):
                continue
            c0 = meet - d * speed * t_meet  # its centre at t = 0
            vel = [_r(d[0] * speed), _r(d[1] * speed)]
            if disc:
                obstacles.append(
                    {"disc": {"centre": [_r(c0[0]), _r(c0[1])], "radius": _r(size)}, "velocity": vel}
                )
            else:
                h = size / 2
                obstacles.append(
                    {
                        "vertices": [
                            [_r(c0[0] - h), _r(c0[1] - h)],
                            [_r(c0[0] + h), _r(c0[1] - h)],
                            [_r(c0[0] + h), _r(c0[1] + h)],
                            [_r(c0[0] - h), _r(c0[1] + h)],
                        ],
                        "velocity": vel,
                    }
                )
            break
        else:
            return None
    robots = [
        {"id": f"r{j}", "radius": RADIUS_M, "start": [*a, _r(rng.uniform(-0.6, 0.6))], "goal": b}
        for j, (a, b) in enumerate(zip(starts, goals, strict=True))
    ]
    return {
        "name": name,
        "description": f"moving: {len(obstacles)} moving obstacle(s) timed to cross the robots' ways",
        "arena": {"x": [_r(-W), _r(W)], "y": [_r(-H), _r(H)]},
        "robots": robots,
        "obstacles": obstacles,
        "formation": {"leader": "r0"},
        "weights": {"goal": 0.35, "smooth": 0.45, "ref": 0.1, "leader": 0.1},
        "limits": {"v_max": v_max, "omega_max": 2.0},
        "d_min": D_MIN_M,
    }


def moving_scenarios(seed: int, count: int, prefix: str = "moving") -> list[dict[str, Any]]:
    """``count`` valid :func:`moving_scenario` draws from ``seed`` (names ``{prefix}_{seed}_{draw}``).

    Raises
    ------
    ScenarioError
        When 50 draws per scenario did not give ``count`` valid ones.
    """
    rng = np.random.default_rng(seed)
    out: list[dict[str, Any]] = []
    draws = 0
    while len(out) < count:
        if draws >= 50 * max(count, 1):
            raise ScenarioError(f"only {len(out)} of {count} moving scenarios in {draws} draws (seed {seed})")
        data = moving_scenario(rng, f"{prefix}_{seed}_{draws}")
        draws += 1
        if data is None:
            continue
        try:
            scenario_from_dict(data)
        except ScenarioError:
            continue
        out.append(data)
    return out
