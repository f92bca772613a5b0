"""Exceptions of :mod:`floor_projector`.

Every error the package raises on purpose derives from :class:`ProjectorError`, so an entry script can
catch that one class, print its one-line message and exit with status 2.

Entry points
------------
:class:`ProjectorError`
    Base class; catch this in entry scripts.
:class:`ProjectorConfigError`
    A homography file, a pattern or another input is malformed (the message names the file, key and
    value).
:class:`ProjectorCalibrationError`
    The floor-to-projector homography cannot be solved from the markers the camera saw.
:class:`DisplayError`
    The full-screen window cannot be opened (no display, no pygame, a size that does not match).
"""

from __future__ import annotations

from formation_planner.exceptions import FormationError


class ProjectorError(FormationError):
    """Base class of every error raised on purpose by :mod:`floor_projector`."""


class ProjectorConfigError(ProjectorError, ValueError):
    """An input is malformed; the message names the file, the key and the value."""


class ProjectorCalibrationError(ProjectorError, RuntimeError):
    """The homography cannot be solved (too few markers seen, degenerate layout, large errors)."""


class DisplayError(ProjectorError, RuntimeError):
    """The full-screen window cannot be opened or does not have the projector's size."""
