"""The stack's YAML loading and value checks (:class:`formation_planner.config.Validator`), raising this
package's :class:`~overhead_tracker.exceptions.ConfigError` (pure; no OpenCV, no ROS).

Entry points
------------
:func:`load_yaml`
    Read a YAML mapping from a file, with an error naming the file when it is missing or malformed.
:func:`as_float`, :func:`as_int`, :func:`as_vector`, :func:`as_str`, :func:`as_mapping`, :func:`check_keys`
    Convert one value, naming the key (``where``) and the value in every error.
:func:`from_mapping`, :func:`check_ranges`, :func:`to_mapping`
    Build a frozen settings dataclass from a mapping (field metadata gives ``ge``, ``gt``, ``le``,
    ``lt`` bounds), re-check one, and turn one back into plain values.
"""

from __future__ import annotations

from formation_planner.config import Validator, to_mapping

from .exceptions import ConfigError

_config = Validator(ConfigError)
load_yaml = _config.load_yaml
check_keys = _config.check_keys
as_mapping = _config.as_mapping
as_float = _config.as_float
as_int = _config.as_int
as_str = _config.as_str
as_vector = _config.as_vector
from_mapping = _config.from_mapping
check_ranges = _config.check_ranges

__all__ = [
    "as_float",
    "as_int",
    "as_mapping",
    "as_str",
    "as_vector",
    "check_keys",
    "check_ranges",
    "from_mapping",
    "load_yaml",
    "to_mapping",
]
