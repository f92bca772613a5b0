"""Conversions between the planner's types (arrays, plans) and ROS messages.

Importing this module needs no ROS: the functions that build messages import their message packages
when called; the readers only use attributes, so they work as well on rclpy messages as on the objects
``rosbags`` deserialises from a bag.

Entry points
------------
Times: :func:`stamp_to_seconds`, :func:`seconds_to_stamp`, :func:`stamp_to_ns`, :func:`ns_to_stamp`.
Headings: :func:`yaw_to_quaternion`, :func:`quaternion_to_yaw`.
Poses: :func:`pose_to_msg`, :func:`pose_from_msg` (``geometry_msgs/PoseStamped``).
Plans: :func:`plan_to_paths` (a joint :class:`formation_planner.plan.Plan` to one ``nav_msgs/Path`` per
robot), :func:`path_from_arrays`, :func:`path_to_arrays` (a Path back to times, states and the
feedforward inputs of :func:`infer_inputs`).
Commands: :func:`twist_to_msg`, :func:`twist_from_msg` (``Twist`` or ``TwistStamped``).
Markers: :func:`markers_to_msg`.
Live obstacles (``/formation/obstacles``, :mod:`formation_msgs_py.obstacles`): :func:`obstacles_from_msg`
(a ``MarkerArray`` to checked :class:`~formation_msgs_py.obstacles.ObstacleUpdate` values and the
reasons of the markers it skipped), :func:`obstacles_to_msg`.
Diagnostics: :func:`diagnostics_to_msg` (``diagnostic_msgs/DiagnosticArray`` of
:class:`~formation_msgs_py.diagnostics.DiagnosticReport`).

Every plan pose is stamped with the time it is due and the Path header with the plan's first time
(``t0``); all poses are in the ``world`` frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from .diagnostics import DiagnosticReport
from .markers import OBSTACLE_COLOUR, MarkerSpec
from .names import WORLD_FRAME
from .obstacles import (
    MAX_MARKERS,
    ObstacleAction,
    ObstacleError,
    ObstacleUpdate,
    check_disc,
    check_lifetime,
    check_polygon,
    disc_vertices,
    obstacle_name,
    parse_text,
)

FloatArray = NDArray[np.float64]


class ConversionError(ValueError):
    """A message that cannot be used (NaN, wrong frame, times that do not increase...)."""


# --- time ------------------------------------------------------------------------------------------------


def stamp_to_ns(stamp: Any) -> int:
    """``builtin_interfaces/Time`` (or anything with ``sec`` and ``nanosec``) to integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def stamp_to_seconds(stamp: Any) -> float:
    return stamp_to_ns(stamp) * 1e-9


def ns_to_stamp(ns: int) -> Any:
    from builtin_interfaces.msg import Time

    ns = int(ns)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def seconds_to_stamp(t: float) -> Any:
    return ns_to_stamp(round(t * 1e9))


# --- headings -------------------------------------------------------------------------------------------


def yaw_to_quaternion(theta: float) -> tuple[float, float, float, float]:
    """Quaternion ``(x, y, z, w)`` of a rotation by ``theta`` (rad) about z."""
    return 0.0, 0.0, math.sin(0.5 * theta), math.cos(0.5 * theta)


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """Heading (rotation about z) of a quaternion, rad in [-pi, pi]."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


# --- poses ----------------------------------------------------------------------------------------------


def pose_to_msg(
    x: float,
    y: float,
    theta: float,
    t: float | None = None,
    stamp_ns: int | None = None,
    frame: str = WORLD_FRAME,
) -> Any:
    """A ``geometry_msgs/PoseStamped`` at ``(x, y, theta)`` stamped ``stamp_ns`` (or ``t`` seconds)."""
    from geometry_msgs.msg import PoseStamped

    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.header.stamp = ns_to_stamp(stamp_ns) if stamp_ns is not None else seconds_to_stamp(t or 0.0)
    msg.pose.position.x = float(x)
    msg.pose.position.y = float(y)
    _qx, _qy, qz, qw = yaw_to_quaternion(theta)
    msg.pose.orientation.z = qz
    msg.pose.orientation.w = qw
    return msg


def pose_from_msg(msg: Any, frame: str | None = WORLD_FRAME) -> tuple[float, float, float, float]:
    """``(x, y, theta, stamp_s)`` of a ``PoseStamped``.

    Raises
    ------
    ConversionError
        For NaN or infinite values, a zero quaternion, or a frame other than ``frame`` (None: any).
    """
    if frame is not None and msg.header.frame_id not in (frame, ""):
        raise ConversionError(f"pose in frame {msg.header.frame_id!r}, expected {frame!r}")
    p, q = msg.pose.position, msg.pose.orientation
    vals = (p.x, p.y, q.x, q.y, q.z, q.w)
    if not all(math.isfinite(float(v)) for v in vals):
        raise ConversionError(
            f"pose has NaN or infinite values: position ({p.x}, {p.y}), orientation {vals[2:]}"
        )
    if q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w < 1e-12:
        raise ConversionError("pose orientation is a zero quaternion")
    return float(p.x), float(p.y), quaternion_to_yaw(q.x, q.y, q.z, q.w), stamp_to_seconds(msg.header.stamp)


# --- plans ----------------------------------------------------------------------------------------------


class _JointPlan(Protocol):
    ids: tuple[str, ...]
    t0: float
    dt: float
    states: FloatArray


def path_from_arrays(times_ns: Sequence[int], states: FloatArray, frame: str = WORLD_FRAME) -> Any:
    """A ``nav_msgs/Path`` through ``states`` (N+1, 3), pose k stamped ``times_ns[k]``; header: the first."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path

    msg = Path()
    msg.header.frame_id = frame
    msg.header.stamp = ns_to_stamp(times_ns[0])
    poses = []
    for tk, (x, y, th) in zip(times_ns, np.asarray(states, dtype=float), strict=True):
        ps = PoseStamped()
        ps.header.frame_id = frame
        ps.header.stamp = ns_to_stamp(tk)
        ps.pose.position.x = float(x)
        ps.pose.position.y = float(y)
        _, _, qz, qw = yaw_to_quaternion(float(th))
        ps.pose.orientation.z = qz
        ps.pose.orientation.w = qw
        poses.append(ps)
    msg.poses = poses
    return msg


def plan_times_ns(t0: float, dt: float, n: int) -> list[int]:
    """Integer-nanosecond times ``t0 + k dt`` for k < n (rounded once, so equal plans stamp equally)."""
    return plan_times_ns_from(round(t0 * 1e9), dt, n)


def plan_times_ns_from(t0_ns: int, dt: float, n: int) -> list[int]:
    """Integer-nanosecond times ``t0_ns + k dt`` for k < n."""
    step = dt * 1e9
    return [int(t0_ns) + round(k * step) for k in range(n)]


def t0_ns_on_grid(t0: float, dt: float, anchor_t0: float, anchor_ns: int, tol_s: float = 1e-6) -> int | None:
    """Exact nanosecond time of ``t0`` when it lies on the grid ``anchor_t0 + m dt`` (m >= 0), else None.

    A plan kept as a fallback is the previous plan trimmed by whole steps: its float ``t0`` is the
    previous ``t0`` plus ``m dt``. Stamping it from ``anchor_ns`` (the previous plan's exact first stamp)
    keeps its pose stamps identical to the ones already published; rounding the float ``t0`` (about
    1.8e9 s of ROS time, so 240 ns resolution) would move them by up to a few hundred nanoseconds.
    """
    if not (dt > 0 and math.isfinite(t0) and math.isfinite(anchor_t0)):
        return None
    m = round((t0 - anchor_t0) / dt)
    if m < 0 or abs(t0 - (anchor_t0 + m * dt)) > tol_s:
        return None
    return int(anchor_ns) + round(m * dt * 1e9)


def plan_to_paths(plan: _JointPlan, frame: str = WORLD_FRAME, t0_ns: int | None = None) -> dict[str, Any]:
    """One ``nav_msgs/Path`` per robot of a joint plan (times in seconds of ROS time); ``t0_ns`` gives
    the first time exactly (e.g. the pose stamp the plan was made from; default: ``plan.t0`` rounded)."""
    n = plan.states.shape[1]
    times = plan_times_ns(plan.t0, plan.dt, n) if t0_ns is None else plan_times_ns_from(t0_ns, plan.dt, n)
    return {rid: path_from_arrays(times, plan.states[r], frame) for r, rid in enumerate(plan.ids)}


def infer_inputs(times: FloatArray, states: FloatArray) -> FloatArray:
    """Feedforward ``(v, omega)`` (N, 2) held over each step of a path (N+1 samples).

    ``omega`` is the heading change (shorter arc) over the step's duration; ``|v|`` the step's length
    divided by its duration, forward or backward as the step goes along the mid-step heading or against
    it. Euler steps (``v dt`` along the heading at the start) and midpoint steps (``v dt`` along the
    heading at mid-step) have the same length, so this recovers the planned inputs of both of the
    planners' discretisations exactly (projecting on the start heading, as before, gave the midpoint
    plans of the MILP a speed too low by ``cos(omega dt / 2)``).
    """
    t = np.asarray(times, dtype=float)
    s = np.asarray(states, dtype=float)
    if len(t) < 2:
        return np.zeros((0, 2))
    dt = np.diff(t)
    d = np.diff(s[:, :2], axis=0)
    dth = (np.diff(s[:, 2]) + np.pi) % (2 * np.pi) - np.pi
    mid = s[:-1, 2] + 0.5 * dth
    along = d[:, 0] * np.cos(mid) + d[:, 1] * np.sin(mid)
    v = np.hypot(d[:, 0], d[:, 1]) * np.where(along < 0.0, -1.0, 1.0) / dt
    return np.asarray(np.stack([v, dth / dt], axis=1))


def path_to_arrays(msg: Any, frame: str | None = WORLD_FRAME) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Times (N+1,) in s, states (N+1, 3) with unwrapped headings and inputs (N, 2) of a Path.

    Raises
    ------
    ConversionError
        For an empty path, another frame, NaN values or times that do not strictly increase.
    """
    if frame is not None and msg.header.frame_id not in (frame, ""):
        raise ConversionError(f"plan in frame {msg.header.frame_id!r}, expected {frame!r}")
    n = len(msg.poses)
    if n == 0:
        raise ConversionError("plan has no poses")
    ns = np.empty(n, dtype=np.int64)
    states = np.empty((n, 3))
    for k, ps in enumerate(msg.poses):
        if frame is not None and ps.header.frame_id not in (frame, ""):
            raise ConversionError(f"plan pose {k} in frame {ps.header.frame_id!r}, expected {frame!r}")
        x, y, th, _ = pose_from_msg(ps, None)
        ns[k] = stamp_to_ns(ps.header.stamp)
        states[k] = (x, y, th)
    times: FloatArray = np.asarray(ns * 1e-9, dtype=float)
    if n > 1 and not np.all(np.diff(ns) > 0):
        raise ConversionError(
            "plan pose stamps must strictly increase (each pose is stamped with its due time)"
        )
    if ns[0] <= 0:
        raise ConversionError("plan poses are not stamped (stamp 0): each pose needs the time it is due")
    states[:, 2] = np.unwrap(states[:, 2])
    # step durations from the integer stamps: float seconds since the epoch resolve only ~0.2 us
    return times, states, infer_inputs((ns - ns[0]) * 1e-9, states)


# --- commands -------------------------------------------------------------------------------------------


def twist_to_msg(v: float, omega: float, stamped: bool = False, stamp_ns: int = 0, frame: str = "") -> Any:
    """``geometry_msgs/Twist`` (or ``TwistStamped``) with ``linear.x = v`` and ``angular.z = omega``."""
    from geometry_msgs.msg import Twist, TwistStamped

    tw = Twist()
    tw.linear.x = float(v)
    tw.angular.z = float(omega)
    if not stamped:
        return tw
    msg = TwistStamped()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame
    msg.twist = tw
    return msg


def twist_from_msg(msg: Any) -> tuple[float, float]:
    """``(v, omega)`` of a ``Twist`` or ``TwistStamped``; raises ConversionError on NaN."""
    tw = msg.twist if hasattr(msg, "twist") else msg
    v, w = float(tw.linear.x), float(tw.angular.z)
    if not (math.isfinite(v) and math.isfinite(w)):
        raise ConversionError(f"velocity command has NaN or infinite values: v={v}, omega={w}")
    return v, w


# --- markers --------------------------------------------------------------------------------------------


def markers_to_msg(specs: Sequence[MarkerSpec], stamp_ns: int, frame: str = WORLD_FRAME) -> Any:
    """A ``visualization_msgs/MarkerArray``: a DELETEALL, then every spec."""
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray

    kinds = {"line_strip": Marker.LINE_STRIP, "cylinder": Marker.CYLINDER, "text": Marker.TEXT_VIEW_FACING}
    stamp = ns_to_stamp(stamp_ns)
    clear = Marker()
    clear.header.frame_id = frame
    clear.header.stamp = stamp
    clear.action = Marker.DELETEALL
    out = [clear]
    for s in specs:
        m = Marker()
        m.header.frame_id = frame
        m.header.stamp = stamp
        m.ns = s.ns
        m.id = int(s.marker_id)
        m.type = kinds[s.kind]
        m.action = Marker.ADD
        m.scale.x, m.scale.y, m.scale.z = (float(v) for v in s.scale)
        m.color.r, m.color.g, m.color.b, m.color.a = (float(v) for v in s.colour)
        m.pose.orientation.w = 1.0
        if s.kind == "line_strip":
            m.points = [Point(x=float(x), y=float(y), z=0.0) for x, y in s.points]
        else:
            m.pose.position.x, m.pose.position.y = float(s.position[0]), float(s.position[1])
            m.pose.position.z = s.scale[2] / 2.0 if s.kind == "cylinder" else 0.25
            m.text = s.text
        out.append(m)
    arr = MarkerArray()
    arr.markers = out
    return arr


# --- live obstacles -------------------------------------------------------------------------------------

#: ``visualization_msgs/Marker`` constants (kept here so that the readers need no ROS import).
_LINE_STRIP, _CYLINDER = 4, 3
_ADD, _DELETE, _DELETEALL = 0, 2, 3
#: Line width of an obstacle outline, m; height of a disc drawn as a cylinder, m.
OBSTACLE_LINE_M = 0.02
OBSTACLE_HEIGHT_M = 0.3


def duration_to_seconds(d: Any) -> float:
    """``builtin_interfaces/Duration`` to seconds."""
    return int(d.sec) + int(d.nanosec) * 1e-9


def _marker_yaw(m: Any, name: str) -> tuple[float, float, float]:
    """``(x, y, yaw)`` of a marker's pose (a rotation about z only)."""
    p, q = m.pose.position, m.pose.orientation
    vals = [float(v) for v in (p.x, p.y, p.z, q.x, q.y, q.z, q.w)]
    if not all(math.isfinite(v) for v in vals):
        raise ObstacleError(f"pose has NaN or infinite values {vals}", name)
    qx, qy, qz, qw = vals[3:]
    n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if n < 1e-9:  # an unset pose: identity (RViz does the same with a warning)
        return vals[0], vals[1], 0.0
    if math.hypot(qx, qy) / n > 1e-6:
        raise ObstacleError("pose is tilted (rotation about x or y): obstacles lie on the floor", name)
    return vals[0], vals[1], quaternion_to_yaw(qx / n, qy / n, qz / n, qw / n)


def obstacle_from_marker(m: Any, frame: str = WORLD_FRAME) -> ObstacleUpdate:
    """One marker of ``/formation/obstacles`` as a checked update (see :mod:`formation_msgs_py.obstacles`).

    Raises
    ------
    ObstacleError
        Naming the obstacle and the reason.
    """
    ns, mid = str(m.ns), int(m.id)
    name = obstacle_name(ns, mid)
    action = int(m.action)
    if action == _DELETEALL:
        return ObstacleUpdate(ObstacleAction.DELETEALL, ns, mid)
    if not ns.strip():
        raise ObstacleError("ns is empty: every obstacle needs a namespace (ns) to be named by", name)
    if action == _DELETE:
        return ObstacleUpdate(ObstacleAction.DELETE, ns, mid)
    if action != _ADD:
        raise ObstacleError(f"unknown action {action} (0 ADD, 2 DELETE, 3 DELETEALL)", name)
    fid = str(m.header.frame_id)
    if fid not in (frame, ""):
        raise ObstacleError(f"frame {fid!r} is not {frame!r} (the planner does not transform)", name)
    stamp = stamp_to_ns(m.header.stamp)
    if stamp < 0:
        raise ObstacleError(f"stamp {stamp} ns is negative", name)
    lifetime = check_lifetime(duration_to_seconds(m.lifetime), name)
    velocity, label = parse_text(str(m.text), name)
    x, y, yaw = _marker_yaw(m, name)
    disc = None
    if int(m.type) == _LINE_STRIP:
        c, s = math.cos(yaw), math.sin(yaw)
        pts = []
        for k, p in enumerate(m.points):
            px, py = float(p.x), float(p.y)
            if not (math.isfinite(px) and math.isfinite(py)):
                raise ObstacleError(f"point {k} has NaN or infinite values ({px}, {py})", name)
            pts.append((x + c * px - s * py, y + s * px + c * py))
        verts = check_polygon(pts, name)
    elif int(m.type) == _CYLINDER:
        sx, sy = float(m.scale.x), float(m.scale.y)
        if not (math.isfinite(sx) and math.isfinite(sy)):
            raise ObstacleError(f"scale has NaN or infinite values ({sx}, {sy})", name)
        if abs(sx - sy) > 1e-6 * max(abs(sx), 1.0):
            raise ObstacleError(
                f"a CYLINDER obstacle is a disc: scale.x {sx:g} must equal scale.y {sy:g}", name
            )
        disc = check_disc(x, y, 0.5 * sx, name)
        verts = disc_vertices(*disc)
    else:
        raise ObstacleError(
            f"marker type {int(m.type)} is not an obstacle shape (4 LINE_STRIP polygon, 3 CYLINDER disc)",
            name,
        )
    return ObstacleUpdate(ObstacleAction.ADD, ns, mid, verts, velocity, stamp, lifetime, label, disc)


def obstacles_from_msg(
    msg: Any, frame: str = WORLD_FRAME
) -> tuple[list[ObstacleUpdate], list[ObstacleError]]:
    """The updates of a ``/formation/obstacles`` ``MarkerArray``, in message order, and the reasons of
    the markers that were skipped (a bad marker does not stop the others)."""
    markers = list(msg.markers)
    if len(markers) > MAX_MARKERS:
        return [], [ObstacleError(f"message has {len(markers)} markers, more than {MAX_MARKERS}: ignored")]
    out: list[ObstacleUpdate] = []
    errors: list[ObstacleError] = []
    for m in markers:
        try:
            out.append(obstacle_from_marker(m, frame))
        except ObstacleError as ex:
            errors.append(ex)
        except (AttributeError, TypeError, ValueError, OverflowError) as ex:  # not a Marker at all
            errors.append(ObstacleError(f"unreadable marker: {type(ex).__name__}: {ex}"))
    return out, errors


def obstacles_to_msg(
    updates: Sequence[ObstacleUpdate], stamp_ns: int | None = None, frame: str = WORLD_FRAME
) -> Any:
    """A ``MarkerArray`` of ``updates`` (each stamped with its own ``stamp_ns``, or ``stamp_ns``): what
    :func:`obstacles_from_msg` reads back. A disc travels as a ``CYLINDER``, a polygon as a closed
    ``LINE_STRIP``."""
    from builtin_interfaces.msg import Duration
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray

    out = []
    for u in updates:
        m = Marker()
        m.header.frame_id = frame
        ns = u.stamp_ns if u.stamp_ns or stamp_ns is None else stamp_ns
        m.header.stamp = ns_to_stamp(ns)
        m.ns = u.ns
        m.id = int(u.marker_id)
        m.pose.orientation.w = 1.0
        m.color.r, m.color.g, m.color.b, m.color.a = (float(v) for v in OBSTACLE_COLOUR)
        if u.action is ObstacleAction.DELETE:
            m.action = Marker.DELETE
        elif u.action is ObstacleAction.DELETEALL:
            m.action = Marker.DELETEALL
        else:
            m.action = Marker.ADD
            life_ns = round(u.lifetime_s * 1e9)
            m.lifetime = Duration(sec=life_ns // 1_000_000_000, nanosec=life_ns % 1_000_000_000)
            m.text = u.text()
            if u.disc is not None:
                m.type = Marker.CYLINDER
                m.pose.position.x, m.pose.position.y = float(u.disc[0]), float(u.disc[1])
                m.pose.position.z = 0.5 * OBSTACLE_HEIGHT_M
                m.scale.x = m.scale.y = 2.0 * float(u.disc[2])
                m.scale.z = OBSTACLE_HEIGHT_M
            else:
                m.type = Marker.LINE_STRIP
                m.scale.x = OBSTACLE_LINE_M
                pts = [*u.vertices, u.vertices[0]]
                m.points = [Point(x=float(x), y=float(y), z=0.0) for x, y in pts]
        out.append(m)
    arr = MarkerArray()
    arr.markers = out
    return arr


# --- diagnostics ----------------------------------------------------------------------------------------


def diagnostics_to_msg(reports: Sequence[DiagnosticReport], stamp_ns: int) -> Any:
    """A ``diagnostic_msgs/DiagnosticArray`` holding one ``DiagnosticStatus`` per report."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    arr = DiagnosticArray()
    arr.header.stamp = ns_to_stamp(stamp_ns)
    out = []
    for r in reports:
        st = DiagnosticStatus()
        st.level = bytes([int(r.level)])
        st.name = r.name
        st.hardware_id = r.hardware_id
        st.message = r.message
        st.values = [KeyValue(key=k, value=v) for k, v in r.key_values()]
        out.append(st)
    arr.status = out
    return arr


def string_msg(text: str) -> Any:
    from std_msgs.msg import String

    return String(data=text)
