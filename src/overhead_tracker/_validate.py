"""The stack's YAML loading and value checks (:class:`formation_planner.config.Validator`), raising this
package's :class:`~overhead_tracker.exceptions.ConfigError` (pure; no OpenCV, no ROS).

Entry points
------------
:func:`load_yaml`
    Read a YAML mapping from a file, with an error naming the file when it is missing, unreadable, a
    directory, binary (not UTF-8 text) or malformed.
:func:`write_text`, :func:`check_writable`
    Write a text file, or check before any work that an output can be written, with an
    :class:`~overhead_tracker.exceptions.OutputError` naming the file and the reason.
:func:`as_float`, :func:`as_int`, :func:`as_vector`, :func:`as_str`, :func:`as_mapping`, :func:`check_keys`
    Convert one value, naming the key (``where``) and the value in every error.
:func:`from_mapping`, :func:`check_ranges`, :func:`to_mapping`
    Build a frozen settings dataclass from a mapping (field metadata gives ``ge``, ``gt``, ``le``,
    ``lt`` bounds), re-check one, and turn one back into plain values.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from formation_planner.config import Validator, to_mapping

from .exceptions import ConfigError, OutputError

_config = Validator(ConfigError)
check_keys = _config.check_keys
as_mapping = _config.as_mapping
as_float = _config.as_float
as_int = _config.as_int
as_str = _config.as_str
as_vector = _config.as_vector
from_mapping = _config.from_mapping
check_ranges = _config.check_ranges


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read the YAML mapping stored in ``path`` (an empty file is an empty mapping).

    Raises
    ------
    ConfigError
        If the file is missing, unreadable, a directory, not UTF-8 text, not valid YAML, or its top
        level is not a mapping; the message names the file.
    """
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"cannot read {p}: it is a directory, not a file")
    try:
        return _config.load_yaml(p)
    except UnicodeDecodeError:
        raise ConfigError(f"cannot read {p}: not a text file (binary data, or not UTF-8)") from None


def check_writable(path: str | Path, what: str = "") -> None:
    """Raise :class:`OutputError` if ``path`` is a directory or its directory does not exist."""
    p = Path(path)
    name = f"{what} {p}" if what else str(p)
    if p.is_dir():
        raise OutputError(f"cannot write {name}: it is a directory")
    if not p.resolve().parent.is_dir():
        raise OutputError(f"cannot write {name}: directory {p.parent} does not exist")


def write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path``.

    Raises
    ------
    OutputError
        If it cannot be written (missing directory, a directory in the way, permissions, full disk).
    """
    p = Path(path)
    try:
        p.write_text(text)
    except OSError as ex:
        raise OutputError(f"cannot write {p}: {ex.strerror or ex}") from None


__all__ = [
    "as_float",
    "as_int",
    "as_mapping",
    "as_str",
    "as_vector",
    "check_keys",
    "check_ranges",
    "check_writable",
    "from_mapping",
    "load_yaml",
    "to_mapping",
    "write_text",
]
