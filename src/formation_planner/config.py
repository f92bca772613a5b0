"""Typed settings loaded from YAML mappings, with errors that name the key and the value.

Entry points
------------
:func:`from_mapping`
    Build a frozen settings dataclass from a mapping, rejecting unknown keys, wrong types, NaN and
    out-of-range values. Ranges come from each field's metadata (``ge``, ``gt``, ``le``, ``lt``,
    ``choices``).
:func:`load_yaml`
    Read a YAML file into a mapping, with a clear error when it is missing or malformed.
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

from .exceptions import ScenarioError

T = TypeVar("T")


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping from ``path``.

    Raises
    ------
    ScenarioError
        If the file cannot be read, is not valid YAML, or its top level is not a mapping.
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as ex:
        raise ScenarioError(f"cannot read {p}: {ex.strerror or ex}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as ex:
        raise ScenarioError(f"{p} is not valid YAML: {ex}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ScenarioError(f"{p}: the top level must be a mapping, got {type(data).__name__}")
    return data


def check_keys(mapping: Mapping[str, Any], allowed: set[str] | frozenset[str], where: str) -> None:
    """Reject keys of ``mapping`` not in ``allowed``, naming them and the allowed set."""
    unknown = sorted(str(k) for k in mapping if k not in allowed)
    if unknown:
        raise ScenarioError(f"{where}: unknown key(s) {unknown}; allowed keys are {sorted(allowed)}")


def as_float(value: Any, where: str, **rng: float) -> float:
    """Convert ``value`` to a finite float, checking optional ``ge``/``gt``/``le``/``lt`` bounds."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{where} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ScenarioError(f"{where} must be finite, got {value!r}")
    _check_range(v, where, rng)
    return v


def as_int(value: Any, where: str, **rng: float) -> int:
    """Convert ``value`` to an int (no bools, no fractional floats), with optional bounds."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or float(value) != int(value):
        raise ScenarioError(f"{where} must be an integer, got {value!r}")
    v = int(value)
    _check_range(v, where, rng)
    return v


def _check_range(v: float, where: str, rng: Mapping[str, float]) -> None:
    if "ge" in rng and not v >= rng["ge"]:
        raise ScenarioError(f"{where} must be >= {rng['ge']}, got {v}")
    if "gt" in rng and not v > rng["gt"]:
        raise ScenarioError(f"{where} must be > {rng['gt']}, got {v}")
    if "le" in rng and not v <= rng["le"]:
        raise ScenarioError(f"{where} must be <= {rng['le']}, got {v}")
    if "lt" in rng and not v < rng["lt"]:
        raise ScenarioError(f"{where} must be < {rng['lt']}, got {v}")


def as_vector(value: Any, where: str, length: int | tuple[int, ...]) -> tuple[float, ...]:
    """A list of finite numbers of the given length (or one of several lengths)."""
    lengths = (length,) if isinstance(length, int) else length
    if not isinstance(value, (list, tuple)) or len(value) not in lengths:
        want = " or ".join(str(n) for n in lengths)
        raise ScenarioError(f"{where} must be a list of {want} numbers, got {value!r}")
    return tuple(as_float(x, f"{where}[{i}]") for i, x in enumerate(value))


_RANGE_KEYS = ("ge", "gt", "le", "lt")


def _convert(value: Any, tp: Any, where: str, meta: Mapping[str, Any]) -> Any:
    rng = {k: meta[k] for k in _RANGE_KEYS if k in meta}
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _convert(value, args[0], where, meta)
    if tp is float:
        return as_float(value, where, **rng)
    if tp is int:
        return as_int(value, where, **rng)
    if tp is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{where} must be true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str) or not value:
            raise ScenarioError(f"{where} must be a non-empty string, got {value!r}")
        if "choices" in meta and value not in meta["choices"]:
            raise ScenarioError(f"{where} must be one of {sorted(meta['choices'])}, got {value!r}")
        return value
    if isinstance(tp, type) and issubclass(tp, Enum):
        try:
            return tp(value)
        except ValueError:
            raise ScenarioError(f"{where} must be one of {[m.value for m in tp]}, got {value!r}") from None
    if origin is tuple:
        targs = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ScenarioError(f"{where} must be a list, got {value!r}")
        if len(targs) == 2 and targs[1] is Ellipsis:
            return tuple(_convert(x, targs[0], f"{where}[{i}]", meta) for i, x in enumerate(value))
        if len(value) != len(targs):
            raise ScenarioError(f"{where} must be a list of {len(targs)} values, got {value!r}")
        return tuple(
            _convert(x, a, f"{where}[{i}]", meta) for i, (x, a) in enumerate(zip(value, targs, strict=True))
        )
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        if not isinstance(value, Mapping):
            raise ScenarioError(f"{where} must be a mapping, got {value!r}")
        return from_mapping(tp, value, where)
    raise TypeError(f"unsupported settings type {tp!r} at {where}")  # a programming error


def from_mapping(cls: type[T], mapping: Mapping[str, Any] | None, where: str) -> T:
    """Build the frozen dataclass ``cls`` from ``mapping``; missing keys take the field defaults.

    Parameters
    ----------
    cls : type
        A dataclass whose fields are float, int, bool, str, Enum, tuples of those, nested dataclasses
        or ``X | None``. Field metadata may give ``ge``, ``gt``, ``le``, ``lt`` and ``choices``.
    mapping : mapping or None
        Values read from YAML (None means all defaults).
    where : str
        Dotted path of the mapping in its file, used in error messages.

    Raises
    ------
    ScenarioError
        Naming the key and the value for unknown keys, wrong types, NaN or out-of-range values.
    """
    if mapping is None:
        mapping = {}
    if not isinstance(mapping, Mapping):
        raise ScenarioError(f"{where} must be a mapping, got {mapping!r}")
    assert dataclasses.is_dataclass(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    check_keys(mapping, set(fields), where)
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for name, value in mapping.items():
        f = fields[name]
        kwargs[name] = _convert(value, hints[name], f"{where}.{name}", f.metadata)
    try:
        obj = cls(**kwargs)
    except TypeError as ex:
        raise ScenarioError(f"{where}: {ex}") from None
    validate = getattr(obj, "validate", None)
    if callable(validate):
        validate(where)
    return obj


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
