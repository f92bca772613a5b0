"""Health reports in the standard ``diagnostic_msgs/DiagnosticArray`` form (pure: no ROS import).

Every node of the stack (planner, drivers, motors nodes, tracker, simulator) publishes one
:class:`DiagnosticReport` per second on ``/diagnostics`` (:data:`formation_msgs_py.names.DIAGNOSTICS_TOPIC`),
the way ROS drivers do, so that ``rqt_robot_monitor``, Foxglove's diagnostics panels and the
``diagnostic_aggregator`` read them. The JSON status topics stay: they carry the detail.

Entry points
------------
:class:`Level`
    ``OK``, ``WARN``, ``ERROR``, ``STALE`` (the byte values of ``diagnostic_msgs/DiagnosticStatus``).
:class:`DiagnosticReport`
    One ``DiagnosticStatus``: ``name`` (the node's fully qualified name), ``hardware_id`` (robot id or
    camera), level, message and key values.
:func:`worst`
    The most severe of several levels (``STALE`` counts between ``WARN`` and ``ERROR``).
:func:`key_value`
    A value formatted for a ``KeyValue`` (numbers rounded, ``None`` as ``-``).

:func:`formation_msgs_py.convert.diagnostics_to_msg` builds the ROS message.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from enum import IntEnum


class Level(IntEnum):
    """``diagnostic_msgs/DiagnosticStatus`` levels (the message's byte constants)."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


#: Severity order used by :func:`worst`: a stale input is worse than a warning, better than an error.
_SEVERITY = {Level.OK: 0, Level.WARN: 1, Level.STALE: 2, Level.ERROR: 3}


def worst(levels: Iterable[Level]) -> Level:
    """The most severe level of ``levels`` (``OK`` for none)."""
    out = Level.OK
    for lv in levels:
        if _SEVERITY[Level(lv)] > _SEVERITY[out]:
            out = Level(lv)
    return out


def key_value(value: object, digits: int = 4) -> str:
    """``value`` as the string of a ``diagnostic_msgs/KeyValue`` (floats rounded to ``digits``)."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        return f"{round(value, digits):g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(key_value(v, digits) for v in value) + "]"
    return str(value)


@dataclass(frozen=True)
class DiagnosticReport:
    """One ``diagnostic_msgs/DiagnosticStatus``.

    Attributes
    ----------
    name : str
        The reporting node's fully qualified name (``/jetbot1/jetbot_driver``).
    hardware_id : str
        What the status is about: the robot id, or the camera (``camera``, a device path).
    level : Level
    message : str
        One short sentence (why the level is what it is).
    values : mapping of str to object
        Key values (formatted with :func:`key_value`), in insertion order.
    """

    name: str
    hardware_id: str
    level: Level
    message: str
    values: Mapping[str, object] = field(default_factory=dict)

    def key_values(self) -> list[tuple[str, str]]:
        """``(key, value)`` string pairs of :attr:`values`."""
        return [(str(k), key_value(v)) for k, v in self.values.items()]
