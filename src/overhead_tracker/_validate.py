"""Validation helpers shared by the YAML loaders (pure; no OpenCV, no ROS).

Entry points
------------
:func:`load_yaml`
    Read a YAML mapping from a file, with a :class:`~overhead_tracker.exceptions.ConfigError` naming
    the file when it is missing or malformed.
:func:`as_float`, :func:`as_int`, :func:`as_vector`, :func:`as_str`, :func:`check_keys`
    Convert one value, naming the key (``where``) and the value in every error.
:func:`from_mapping`, :func:`to_mapping`
    Build a frozen settings dataclass from a mapping (field metadata gives ``ge``, ``gt``, ``le``,
    ``lt`` bounds) and back.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from enum import Enum
from pathlib import Path
from typing import Any, TypeVar

import yaml

from .exceptions import ConfigError

T = TypeVar("T")

_RANGE_KEYS = ("ge", "gt", "le", "lt")


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read the YAML mapping stored in ``path``.

    Raises
    ------
    ConfigError
        If the file cannot be read, is not valid YAML, or its top level is not a mapping.
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as ex:
        raise ConfigError(f"cannot read {p}: {ex.strerror or ex}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as ex:
        first = str(ex).splitlines()[0] if str(ex) else type(ex).__name__
        raise ConfigError(f"{p} is not valid YAML: {first}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: the top level must be a mapping, got {type(data).__name__}")
    return data


def check_keys(
    mapping: Mapping[Any, Any], allowed: set[str] | frozenset[str], where: str, required: tuple[str, ...] = ()
) -> None:
    """Reject keys of ``mapping`` outside ``allowed`` and missing ``required`` keys, naming them."""
    unknown = sorted(str(k) for k in mapping if k not in allowed)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; allowed keys are {sorted(allowed)}")
    missing = [k for k in required if k not in mapping]
    if missing:
        raise ConfigError(f"{where}: missing required key(s) {missing}")


def as_mapping(value: Any, where: str) -> Mapping[Any, Any]:
    """``value`` if it is a mapping, else a :class:`ConfigError` naming ``where``."""
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where} must be a mapping, got {value!r}")
    return value


def _check_range(v: float, where: str, rng: Mapping[str, float]) -> None:
    if "ge" in rng and not v >= rng["ge"]:
        raise ConfigError(f"{where} must be >= {rng['ge']}, got {v!r}")
    if "gt" in rng and not v > rng["gt"]:
        raise ConfigError(f"{where} must be > {rng['gt']}, got {v!r}")
    if "le" in rng and not v <= rng["le"]:
        raise ConfigError(f"{where} must be <= {rng['le']}, got {v!r}")
    if "lt" in rng and not v < rng["lt"]:
        raise ConfigError(f"{where} must be < {rng['lt']}, got {v!r}")


def as_float(value: Any, where: str, **rng: float) -> float:
    """``value`` as a finite float within the optional ``ge``/``gt``/``le``/``lt`` bounds."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"{where} must be finite, got {value!r}")
    _check_range(v, where, rng)
    return v


def as_int(value: Any, where: str, **rng: float) -> int:
    """``value`` as an int (no bools, no fractional or non-finite floats) within optional bounds."""
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not math.isfinite(float(value))
        or float(value) != int(value)
    ):
        raise ConfigError(f"{where} must be an integer, got {value!r}")
    v = int(value)
    _check_range(v, where, rng)
    return v


def as_str(value: Any, where: str) -> str:
    """``value`` as a non-empty string."""
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{where} must be a non-empty string, got {value!r}")
    return value


def as_vector(value: Any, where: str, length: int) -> tuple[float, ...]:
    """A list of exactly ``length`` finite numbers."""
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise ConfigError(f"{where} must be a list of {length} numbers, got {value!r}")
    return tuple(as_float(x, f"{where}[{i}]") for i, x in enumerate(value))


def _convert(value: Any, tp: Any, where: str, meta: Mapping[str, Any]) -> Any:
    rng = {k: meta[k] for k in _RANGE_KEYS if k in meta}
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None:
            return None
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return _convert(value, args[0], where, meta)
    if tp is float:
        return as_float(value, where, **rng)
    if tp is int:
        return as_int(value, where, **rng)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} must be true or false, got {value!r}")
        return value
    if tp is str:
        return as_str(value, where)
    if isinstance(tp, type) and issubclass(tp, Enum):
        try:
            return tp(value)
        except ValueError:
            raise ConfigError(f"{where} must be one of {[m.value for m in tp]}, got {value!r}") from None
    if origin is tuple:
        targs = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where} must be a list, got {value!r}")
        if len(targs) == 2 and targs[1] is Ellipsis:
            return tuple(_convert(x, targs[0], f"{where}[{i}]", meta) for i, x in enumerate(value))
        if len(value) != len(targs):
            raise ConfigError(f"{where} must be a list of {len(targs)} values, got {value!r}")
        return tuple(
            _convert(x, a, f"{where}[{i}]", meta) for i, (x, a) in enumerate(zip(value, targs, strict=True))
        )
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return from_mapping(tp, as_mapping(value, where), where)
    raise TypeError(f"unsupported settings type {tp!r} at {where}")  # a programming error


def from_mapping(cls: type[T], mapping: Mapping[str, Any] | None, where: str) -> T:
    """Build the frozen dataclass ``cls`` from ``mapping``; missing keys take the field defaults.

    Parameters
    ----------
    cls : type
        A dataclass whose fields are float, int, bool, str, Enum, tuples of those, nested dataclasses
        or ``X | None``. Field metadata may give ``ge``, ``gt``, ``le`` and ``lt`` bounds.
    mapping : mapping or None
        Values read from YAML (None means all defaults).
    where : str
        Path of the mapping in its file, used in error messages.

    Raises
    ------
    ConfigError
        Naming the key and the value for unknown keys, wrong types, NaN or out-of-range values.
    """
    mapping = {} if mapping is None else as_mapping(mapping, where)
    assert dataclasses.is_dataclass(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    check_keys(mapping, set(fields), where)
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for name, value in mapping.items():
        kwargs[name] = _convert(value, hints[name], f"{where}.{name}", fields[name].metadata)
    return cls(**kwargs)


def check_ranges(obj: Any, where: str) -> None:
    """Check every numeric field of the dataclass ``obj`` against its metadata bounds (and NaN)."""
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            continue
        if not math.isfinite(float(v)):
            raise ConfigError(f"{where}.{f.name} must be finite, got {v!r}")
        _check_range(
            float(v), f"{where}.{f.name}", {k: f.metadata[k] for k in _RANGE_KEYS if k in f.metadata}
        )


def to_mapping(obj: Any) -> Any:
    """A dataclass (recursively) as plain YAML/JSON-friendly values."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_mapping(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, Enum):
        return obj.value
    if isinstance(obj, (tuple, list)):
        return [to_mapping(x) for x in obj]
    if isinstance(obj, Mapping):
        return {str(k): to_mapping(v) for k, v in obj.items()}
    return obj
