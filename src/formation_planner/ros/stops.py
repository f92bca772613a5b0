"""How fast and how far a robot stops, measured from recorded samples (pure: numbers in, numbers out).

Used by ``scripts/bench_stops.py`` (stop latencies and travel on the simulated lab) and the ROS tests.

:func:`motion_stop`
    From a robot's true positions (stamped samples): seconds from an event until it is still (moves
    less than ``still_m`` over ``window_s``) and the distance it travelled from the event on.
:func:`commands_zero_after`
    From a robot's stamped velocity commands: seconds from an event until its commands are zero for
    good (the first zero command stamped after the event after which no command moves it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def motion_stop(
    times: Sequence[float],
    xy: Sequence[Sequence[float]],
    t_event: float,
    still_m: float = 0.002,
    window_s: float = 0.2,
) -> tuple[float | None, float]:
    """``(latency, travel)``: seconds from ``t_event`` until the robot is still (None: never within the
    samples) and metres between its position at ``t_event`` (interpolated) and its last sample.

    Parameters
    ----------
    times : sequence of float, shape (K,)
        Sample stamps, s (any order).
    xy : sequence of (x, y), shape (K, 2)
        True positions, m.
    """
    t = np.asarray(times, dtype=float)
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    order = np.argsort(t, kind="stable")
    t, p = t[order], p[order]
    if len(t) < 3 or t[-1] < t_event:
        return None, math.nan
    p0 = np.array([np.interp(t_event, t, p[:, 0]), np.interp(t_event, t, p[:, 1])])
    travel = float(np.hypot(*(p[-1] - p0)))
    for i in np.flatnonzero(t >= t_event - 0.05):
        if t[-1] - t[i] < window_s - 0.05:  # the samples end before a whole window: cannot tell
            break
        later = (t >= t[i]) & (t <= t[i] + window_s)
        if t[later][-1] - t[i] < window_s - 0.05:  # a gap after it (a lost best-effort sample): a later one
            continue
        if float(np.max(np.hypot(*(p[later] - p[i]).T))) < still_m:
            return max(0.0, float(t[i] - t_event)), travel
    return None, travel


def commands_zero_after(stamps: Sequence[float], moving: Sequence[bool], t_event: float) -> float | None:
    """Seconds from ``t_event`` to the first command stamped at or after it that is zero and after which
    every command is zero (None: the commands never settle at zero, or none came after the event)."""
    pairs = sorted((float(s), bool(m)) for s, m in zip(stamps, moving, strict=True) if s >= t_event)
    if not pairs or pairs[-1][1]:
        return None
    last_moving = max((s for s, m in pairs if m), default=None)
    first_zero = next(s for s, m in pairs if not m and (last_moving is None or s > last_moving))
    return first_zero - t_event
