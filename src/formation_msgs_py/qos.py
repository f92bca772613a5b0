"""rclpy QoS profiles built from :mod:`formation_msgs_py.names` settings."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .names import QosSettings


def profile(s: QosSettings) -> QoSProfile:
    """The rclpy profile for ``s`` (keep-last history of ``s.depth``)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=s.depth,
        reliability=ReliabilityPolicy.RELIABLE if s.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if s.transient_local else DurabilityPolicy.VOLATILE,
    )
