"""Exceptions of :mod:`formation_planner`.

Every error the package raises on purpose derives from :class:`FormationError`, so an entry script can
catch that one class and print its message instead of a traceback. Messages name the offending key,
shape or value.
"""

from __future__ import annotations


class FormationError(Exception):
    """Base class of every error raised on purpose by the formation stack."""


class ScenarioError(FormationError, ValueError):
    """A scenario (YAML or dict) is malformed: the message names the key and the value."""


class GeometryError(FormationError, ValueError):
    """A polygon or another geometric input is invalid (NaN, non-convex, self-intersecting...)."""


class ProblemDefinitionError(FormationError, ValueError):
    """A planning problem has inconsistent shapes or values (message names the shapes)."""


class OutputError(FormationError):
    """An output file or directory cannot be created or written (message: the path and the reason)."""
