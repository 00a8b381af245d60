"""Loading frozen dataclass records from TOML tables, with one-line errors.

The loaders of parameter sets, scenarios and grids share these helpers so that every bad value is
reported the same way: ``FILE: [section] key = value: allowed RANGE``; unknown keys suggest the
nearest valid name.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
import types
import typing
from pathlib import Path
from typing import Any

from ..errors import FieldError, InputError

__all__ = ["read_toml", "record_from_table", "block_type", "check_range", "check_finite", "reject_unknown"]


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """Parse a TOML file, turning I/O and syntax errors into :class:`InputError`."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: {what} file not found") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read {what} file ({exc.strerror})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: malformed TOML ({exc})") from None


def reject_unknown(table: dict, allowed: typing.Iterable[str], where: str) -> None:
    """Raise :class:`InputError` naming the first key of ``table`` not in ``allowed``."""
    allowed = list(allowed)
    for key in table:
        if key not in allowed:
            near = difflib.get_close_matches(key, allowed, n=1)
            hint = f"; did you mean {near[0]!r}?" if near else f"; allowed keys: {', '.join(allowed)}"
            raise InputError(f"{where}: unknown key {key!r}{hint}")


def check_finite(name: str, value: float) -> None:
    """Raise :class:`FieldError` if ``value`` is NaN or infinite."""
    if not math.isfinite(value):
        raise FieldError(name, value, "a finite number")


def check_range(name: str, value: float, lo: float | None = None, hi: float | None = None,
                lo_open: bool = False, hi_open: bool = False) -> None:
    """Raise :class:`FieldError` unless ``lo (<|<=) value (<|<=) hi``; NaN is always rejected."""
    check_finite(name, value)
    ok = True
    if lo is not None:
        ok &= value > lo if lo_open else value >= lo
    if hi is not None:
        ok &= value < hi if hi_open else value <= hi
    if not ok:
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        if lo is not None and hi is not None:
            allowed = f"in {left}{lo:g}, {hi:g}{right}"
        elif lo is not None:
            allowed = f"{'>' if lo_open else '>='} {lo:g}"
        else:
            allowed = f"{'<' if hi_open else '<='} {hi:g}"
        raise FieldError(name, value, allowed)


def _coerce(value: Any, annotation: Any, name: str) -> Any:
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType) and type(None) in args:
        # ``X | None``: an optional block or value (absent = None)
        return _coerce(value, next(a for a in args if a is not type(None)), name)
    if origin is tuple and args and typing.get_origin(args[0]) is tuple:
        # a 2-D array: a list of rows of numbers
        if not isinstance(value, list) or not value:
            raise FieldError(name, value, "a list of lists of numbers")
        return tuple(_coerce(row, args[0], name) for row in value)
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise FieldError(name, value, "a number")
        return float(value)
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise FieldError(name, value, "an integer")
        return value
    if annotation is str:
        if not isinstance(value, str):
            raise FieldError(name, value, "a string")
        return value
    if annotation is bool:
        if not isinstance(value, bool):
            raise FieldError(name, value, "true or false")
        return value
    if origin is tuple:
        if not isinstance(value, list) or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
            raise FieldError(name, value, "a list of numbers")
        return tuple(float(x) for x in value)
    return value


def block_type(annotation: Any) -> type | None:
    """The dataclass of a field that holds a nested block (``Block`` or ``Block | None``), else None."""
    args = typing.get_args(annotation) if typing.get_origin(annotation) in (typing.Union, types.UnionType) else ()
    for a in (annotation, *args):
        if dataclasses.is_dataclass(a):
            return a
    return None


def record_from_table(cls: type, table: dict, where: str, defaults_ok: bool = True):
    """Build the frozen dataclass ``cls`` from a TOML table.

    Parameters
    ----------
    cls : type
        A frozen dataclass whose ``__post_init__`` validates ranges with :func:`check_range`.
    table : dict
        The TOML table.
    where : str
        Location prefix for messages, e.g. ``"params.toml: [battery]"``.
    defaults_ok : bool
        Whether fields with defaults may be omitted.
    """
    if not isinstance(table, dict):
        raise InputError(f"{where}: expected a table, got {type(table).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    reject_unknown(table, fields, where)
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for name, f in fields.items():
        has_default = f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
        if name not in table:
            if has_default and defaults_ok:
                continue
            raise InputError(f"{where}: missing key {name!r}")
        block = block_type(hints[name])
        if block is not None:
            # a nested block: the sub-table ``[section.name]`` becomes its own record
            inner = f"{where[:-1]}.{name}]" if where.endswith("]") else f"{where}: [{name}]"
            kwargs[name] = record_from_table(block, table[name], inner, defaults_ok)
            continue
        try:
            kwargs[name] = _coerce(table[name], hints[name], name)
        except FieldError as err:
            raise err.located(where) from None
    try:
        return cls(**kwargs)
    except FieldError as err:
        raise err.located(where) from None
