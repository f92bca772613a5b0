"""Exceptions of :mod:`overhead_tracker`.

Every error the package raises on purpose derives from :class:`TrackerError`, so an entry script can
catch that one class, print its one-line message and exit with status 2 instead of a traceback.
Messages name the offending file, key and value.

Entry points
------------
:class:`TrackerError`
    Base class; catch this in entry scripts.
:class:`ConfigError`
    A YAML input (camera calibration, arena, robots, camera pose, settings) is malformed.
:class:`ImageSizeError`
    A frame's size differs from the camera calibration's ``image_width`` x ``image_height``.
:class:`ImageError`
    An image cannot be read or decoded, or has an unsupported encoding.
:class:`CalibrationError`, :class:`NotEnoughFloorMarkersError`
    The camera pose over the floor cannot be solved from the floor markers seen.
:class:`IntrinsicsError`
    An intrinsic calibration from ChArUco views is refused (too few views, poor coverage, high RMS).
:class:`GeometryError`
    A viewing ray does not meet the requested plane in front of the camera.
:class:`CameraError`
    A live camera source cannot be opened.
:class:`OutputError`
    An output file (calibration, overlay, poses, board image) cannot be written.
"""

from __future__ import annotations


class TrackerError(Exception):
    """Base class of every error raised on purpose by :mod:`overhead_tracker`."""


class ConfigError(TrackerError, ValueError):
    """A configuration input is malformed; the message names the file, the key and the value."""


class ImageSizeError(ConfigError):
    """A frame's size does not match the camera calibration (the message gives both sizes)."""


class ImageError(TrackerError, ValueError):
    """An image is unreadable, corrupt, or has an unsupported encoding or shape."""


class CalibrationError(TrackerError, RuntimeError):
    """The camera pose over the floor cannot be solved."""


class NotEnoughFloorMarkersError(CalibrationError):
    """Fewer floor markers were seen than the calibration needs (see ``CalibrationSettings``)."""


class IntrinsicsError(CalibrationError):
    """An intrinsic calibration cannot be made or is refused; the message gives the reason."""


class GeometryError(TrackerError, ValueError):
    """A viewing ray is parallel to, or points away from, the plane it should meet."""


class CameraError(TrackerError, RuntimeError):
    """A live camera source cannot be opened or configured."""


class OutputError(TrackerError, OSError):
    """An output file cannot be written; the message names it and the reason."""
