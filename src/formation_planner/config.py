"""Typed settings loaded from YAML mappings, with errors that name the key and the value.

One implementation serves every package of the stack: :class:`Validator` raises the error class it
is built with (``ScenarioError`` here, ``overhead_tracker``'s ``ConfigError`` there), and this module's
functions are those of ``Validator(ScenarioError)``.

Entry points
------------
:func:`from_mapping`
    Build a frozen settings dataclass from a mapping, rejecting unknown keys, wrong types, NaN and
    out-of-range values. Ranges come from each field's metadata (``ge``, ``gt``, ``le``, ``lt``,
    ``choices``); a dataclass with a ``validate(where)`` method is checked by it after construction.
:func:`load_yaml`
    Read a YAML file into a mapping, with a clear error when it is missing or malformed.
:func:`as_float`, :func:`as_int`, :func:`as_str`, :func:`as_vector`, :func:`as_mapping`, :func:`check_keys`
    Convert or check one value, naming the key (``where``) and the value in every error.
:func:`check_ranges`, :func:`to_mapping`
    Re-check a built dataclass against its field bounds; a dataclass back to plain values.
"""

from __future__ import annotations

import dataclasses
import math
import stat
import types
import typing
from collections.abc import Mapping
from enum import Enum
from pathlib import Path
from typing import Any, TypeVar

import yaml

from .exceptions import ScenarioError

T = TypeVar("T")

_RANGE_KEYS = ("ge", "gt", "le", "lt")
#: Largest configuration file read, bytes (scenario and settings files are a few kB).
MAX_CONFIG_BYTES = 4 * 1024 * 1024
#: Values (mappings, lists, scalars) a configuration file may hold once its YAML aliases are expanded
#: (a few aliases can make a small file expand to billions), and their deepest nesting.
MAX_CONFIG_VALUES = 200_000
MAX_CONFIG_DEPTH = 64


def short_repr(v: Any, limit: int = 120) -> str:
    """``repr(v)`` cut to ``limit`` characters (error messages quote values from the file)."""
    r = repr(v)
    return r if len(r) <= limit else r[: limit - 3] + "..."


class Validator:
    """The YAML loading and value checks, raising ``error`` (a ``ValueError`` subclass) on bad input.

    Parameters
    ----------
    error : type of Exception
        What every check raises; its message names the key (``where``) and the value.
    """

    def __init__(self, error: type[Exception]) -> None:
        self.error = error

    def load_yaml(self, path: str | Path) -> dict[str, Any]:
        """Read the YAML mapping stored in ``path`` (an empty file is an empty mapping).

        Raises
        ------
        error
            If the file cannot be read, is not valid YAML, or its top level is not a mapping.
        """
        p = Path(path)
        text = self.read_text(p)
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as ex:
            first = str(ex).splitlines()[0] if str(ex) else type(ex).__name__
            raise self.error(f"{p} is not valid YAML: {first}") from None
        except RecursionError:
            raise self.error(f"{p} is not usable YAML: it nests values too deeply") from None
        except ValueError as ex:  # e.g. an integer of more than 4300 digits
            first = str(ex).splitlines()[0].split(";")[0] if str(ex) else type(ex).__name__
            raise self.error(f"{p} is not usable YAML: {first}") from None
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise self.error(f"{p}: the top level must be a mapping, got {type(data).__name__}")
        self._check_extent(data, p)
        return data

    def read_text(self, path: str | Path) -> str:
        """The UTF-8 text of the regular file ``path`` (at most :data:`MAX_CONFIG_BYTES`).

        Raises
        ------
        error
            For a missing, unreadable or special file, a directory, a file too large, or one that is
            not UTF-8 text (binary data, a NUL byte), naming the file.
        """
        p = Path(path)
        try:
            st = p.stat()
            if stat.S_ISDIR(st.st_mode):
                raise self.error(f"cannot read {p}: it is a directory, not a file")
            if not stat.S_ISREG(st.st_mode):
                raise self.error(f"cannot read {p}: not a regular file")
            if st.st_size > MAX_CONFIG_BYTES:
                raise self.error(f"cannot read {p}: {st.st_size} bytes, more than {MAX_CONFIG_BYTES}")
            with p.open("rb") as f:
                raw = f.read(MAX_CONFIG_BYTES + 1)
        except OSError as ex:
            raise self.error(f"cannot read {p}: {ex.strerror or ex}") from None
        if len(raw) > MAX_CONFIG_BYTES:
            raise self.error(f"cannot read {p}: more than {MAX_CONFIG_BYTES} bytes")
        binary = f"cannot read {p}: not a text file (binary data, or not UTF-8)"
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError:
            raise self.error(binary) from None
        if "\x00" in text:  # valid UTF-8, but no text file holds a NUL
            raise self.error(binary)
        return text

    def _check_extent(self, data: Any, p: Path) -> None:
        """At most :data:`MAX_CONFIG_VALUES` values nested at most :data:`MAX_CONFIG_DEPTH` deep."""
        stack: list[tuple[Any, int]] = [(data, 1)]
        count = 0
        while stack:
            v, depth = stack.pop()
            count += 1
            if count > MAX_CONFIG_VALUES:
                raise self.error(
                    f"{p} holds more than {MAX_CONFIG_VALUES} values once its aliases are expanded"
                )
            if depth > MAX_CONFIG_DEPTH:
                raise self.error(f"{p} nests values more than {MAX_CONFIG_DEPTH} levels deep")
            if isinstance(v, dict):
                stack.extend((x, depth + 1) for x in v.values())
            elif isinstance(v, list):
                stack.extend((x, depth + 1) for x in v)

    def check_keys(
        self,
        mapping: Mapping[Any, Any],
        allowed: set[str] | frozenset[str],
        where: str,
        required: tuple[str, ...] = (),
    ) -> None:
        """Reject keys of ``mapping`` outside ``allowed`` and missing ``required`` keys, naming them."""
        unknown = sorted(str(k) for k in mapping if k not in allowed)
        if unknown:
            raise self.error(f"{where}: unknown key(s) {unknown}; allowed keys are {sorted(allowed)}")
        missing = [k for k in required if k not in mapping]
        if missing:
            raise self.error(f"{where}: missing required key(s) {missing}")

    def as_mapping(self, value: Any, where: str) -> Mapping[Any, Any]:
        """``value`` if it is a mapping."""
        if not isinstance(value, Mapping):
            raise self.error(f"{where} must be a mapping, got {short_repr(value)}")
        return value

    def check_range(self, v: float, where: str, rng: Mapping[str, float]) -> None:
        """``v`` within the ``ge``/``gt``/``le``/``lt`` bounds of ``rng`` (those present)."""
        if "ge" in rng and not v >= rng["ge"]:
            raise self.error(f"{where} must be >= {rng['ge']}, got {v!r}")
        if "gt" in rng and not v > rng["gt"]:
            raise self.error(f"{where} must be > {rng['gt']}, got {v!r}")
        if "le" in rng and not v <= rng["le"]:
            raise self.error(f"{where} must be <= {rng['le']}, got {v!r}")
        if "lt" in rng and not v < rng["lt"]:
            raise self.error(f"{where} must be < {rng['lt']}, got {v!r}")

    def as_float(self, value: Any, where: str, **rng: float) -> float:
        """``value`` as a finite float within the optional ``ge``/``gt``/``le``/``lt`` bounds."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(f"{where} must be a number, got {short_repr(value)}")
        v = float(value)
        if not math.isfinite(v):
            raise self.error(f"{where} must be finite, got {short_repr(value)}")
        self.check_range(v, where, rng)
        return v

    def as_int(self, value: Any, where: str, **rng: float) -> int:
        """``value`` as an int (no bools, no fractional or non-finite floats) within optional bounds."""
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(float(value))
            or float(value) != int(value)
        ):
            raise self.error(f"{where} must be an integer, got {short_repr(value)}")
        v = int(value)
        self.check_range(v, where, rng)
        return v

    def as_str(self, value: Any, where: str) -> str:
        """``value`` as a non-empty string."""
        if not isinstance(value, str) or not value:
            raise self.error(f"{where} must be a non-empty string, got {short_repr(value)}")
        return value

    def as_vector(self, value: Any, where: str, length: int | tuple[int, ...]) -> tuple[float, ...]:
        """A list of finite numbers of the given length (or one of several lengths)."""
        lengths = (length,) if isinstance(length, int) else length
        if not isinstance(value, (list, tuple)) or len(value) not in lengths:
            want = " or ".join(str(n) for n in lengths)
            raise self.error(f"{where} must be a list of {want} numbers, got {short_repr(value)}")
        return tuple(self.as_float(x, f"{where}[{i}]") for i, x in enumerate(value))

    def _convert(self, value: Any, tp: Any, where: str, meta: Mapping[str, Any]) -> Any:
        rng = {k: meta[k] for k in _RANGE_KEYS if k in meta}
        origin = typing.get_origin(tp)
        if origin in (typing.Union, types.UnionType):
            if value is None:
                return None
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            return self._convert(value, args[0], where, meta)
        if tp is float:
            return self.as_float(value, where, **rng)
        if tp is int:
            return self.as_int(value, where, **rng)
        if tp is bool:
            if not isinstance(value, bool):
                raise self.error(f"{where} must be true or false, got {short_repr(value)}")
            return value
        if tp is str:
            s = self.as_str(value, where)
            if "choices" in meta and s not in meta["choices"]:
                raise self.error(f"{where} must be one of {sorted(meta['choices'])}, got {short_repr(value)}")
            return s
        if isinstance(tp, type) and issubclass(tp, Enum):
            try:
                return tp(value)
            except ValueError:
                raise self.error(
                    f"{where} must be one of {[m.value for m in tp]}, got {short_repr(value)}"
                ) from None
        if origin is tuple:
            targs = typing.get_args(tp)
            if not isinstance(value, (list, tuple)):
                raise self.error(f"{where} must be a list, got {short_repr(value)}")
            if len(targs) == 2 and targs[1] is Ellipsis:
                return tuple(self._convert(x, targs[0], f"{where}[{i}]", meta) for i, x in enumerate(value))
            if len(value) != len(targs):
                raise self.error(f"{where} must be a list of {len(targs)} values, got {short_repr(value)}")
            return tuple(
                self._convert(x, a, f"{where}[{i}]", meta)
                for i, (x, a) in enumerate(zip(value, targs, strict=True))
            )
        if isinstance(tp, type) and dataclasses.is_dataclass(tp):
            return self.from_mapping(tp, self.as_mapping(value, where), where)
        raise TypeError(f"unsupported settings type {tp!r} at {where}")  # a programming error

    def from_mapping(self, cls: type[T], mapping: Mapping[str, Any] | None, where: str) -> T:
        """Build the frozen dataclass ``cls`` from ``mapping``; missing keys take the field defaults.

        Parameters
        ----------
        cls : type
            A dataclass whose fields are float, int, bool, str, Enum, tuples of those, nested
            dataclasses or ``X | None``. Field metadata may give ``ge``, ``gt``, ``le``, ``lt`` and
            ``choices``. A ``validate(where)`` method, if any, runs on the built object.
        mapping : mapping or None
            Values read from YAML (None means all defaults).
        where : str
            Dotted path of the mapping in its file, used in error messages.

        Raises
        ------
        error
            Naming the key and the value for unknown keys, wrong types, NaN or out-of-range values.
        """
        mapping = {} if mapping is None else self.as_mapping(mapping, where)
        assert dataclasses.is_dataclass(cls)
        fields = {f.name: f for f in dataclasses.fields(cls)}
        self.check_keys(mapping, set(fields), where)
        hints = typing.get_type_hints(cls)
        kwargs: dict[str, Any] = {}
        for name, value in mapping.items():
            kwargs[name] = self._convert(value, hints[name], f"{where}.{name}", fields[name].metadata)
        try:
            obj = cls(**kwargs)
        except TypeError as ex:
            raise self.error(f"{where}: {ex}") from None
        validate = getattr(obj, "validate", None)
        if callable(validate):
            validate(where)
        return obj

    def check_ranges(self, obj: Any, where: str) -> None:
        """Check every numeric field of the dataclass ``obj`` against its metadata bounds (and NaN)."""
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                continue
            if not math.isfinite(float(v)):
                raise self.error(f"{where}.{f.name} must be finite, got {v!r}")
            self.check_range(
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


_scenario = Validator(ScenarioError)
load_yaml = _scenario.load_yaml
check_keys = _scenario.check_keys
as_mapping = _scenario.as_mapping
as_float = _scenario.as_float
as_int = _scenario.as_int
as_str = _scenario.as_str
as_vector = _scenario.as_vector
from_mapping = _scenario.from_mapping
check_ranges = _scenario.check_ranges
