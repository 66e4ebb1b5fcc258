"""What every settings object of admpcc shares: checked fields, a dict form, and dotted changes.

Each component owns one frozen dataclass of its settings (:class:`admpcc.mpcc.MPCCConfig`,
:class:`admpcc.estimation.MHEConfig`, :class:`admpcc.grip.GripSettings`,
:class:`admpcc.paiml.PaimlSettings`, :class:`admpcc.controllers.ControllerSettings`), each field
with its default and a docstring. Its ``__post_init__`` calls :func:`check_fields` with one
checker per field (the functions below): a checker returns the value in its canonical type (a
TOML integer where a float is meant becomes a float, a list a tuple) or raises
:class:`SettingsError` saying what is wrong; the field's name is added here, and
:func:`from_dict` adds the path of the enclosing tables, so that an error reads
``controller.mpcc.T_h: must be a positive integer, got 0``. Defaults live only in the
dataclasses; cross-field checks live in the ``__post_init__`` of the smallest object that holds
both fields.

:func:`to_dict` and :func:`from_dict` are inverse: ``from_dict(type(s), to_dict(s)) == s``. The
dict (JSON- and TOML-ready) is what label sets, models and studies record and compare.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import numbers
import typing
from typing import Any, Callable, TypeVar

T = TypeVar("T")


class SettingsError(ValueError):
    """A bad settings value; ``path`` is the dotted name of the field (``""``: the object)."""

    def __init__(self, path: str, message: str):
        super().__init__(f"{path}: {message}" if path else message)
        self.path, self.message = path, message

    def within(self, prefix: str) -> SettingsError:
        """The same error, named from one table further out."""
        path = ".".join(p for p in (prefix, self.path) if p)
        return type(self)(path, self.message)


# -- checkers: value -> canonical value, or SettingsError("", why) -----------------------------

def _is_number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, numbers.Real) and math.isfinite(value)


def number(lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False) -> Callable[[Any], float]:
    """A finite number in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``)."""

    def check(value):
        if value is None:
            raise SettingsError("", "is missing")
        if not _is_number(value):
            raise SettingsError("", f"must be a number, got {value!r}")
        if (value <= lo if lo_open else value < lo) or value > hi:
            if math.isinf(hi):
                wanted = f"be {'>' if lo_open else '>='} {lo:g}"
            else:
                wanted = f"lie in {'(' if lo_open else '['}{lo:g}, {hi:g}]"
            raise SettingsError("", f"must {wanted}, got {value!r}")
        return float(value)

    return check


positive = number(0.0, lo_open=True)
"""A finite number > 0."""
non_negative = number(0.0)
"""A finite number >= 0."""
share = number(0.0, 1.0, lo_open=True)
"""A share in (0, 1]."""
friction = number(0.0, 2.0, lo_open=True)
"""A peak friction in (0, 2]: SPEC §1 uses 0.5 ... 1.3; 2 leaves room for experiments while
catching a percentage typed as a number."""


def integer(minimum: int = 1) -> Callable[[Any], int]:
    """An integer >= ``minimum``."""

    def check(value):
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            kind = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
            raise SettingsError("", f"must be {kind}, got {value!r}")
        return value

    return check


def flag(value: Any) -> bool:
    """True or False."""
    if not isinstance(value, bool):
        raise SettingsError("", f"must be true or false, got {value!r}")
    return value


def one_of(*choices: str) -> Callable[[Any], str]:
    """One of the strings ``choices``."""

    def check(value):
        if value not in choices:
            raise SettingsError("", f"must be one of {', '.join(choices)}, got {value!r}")
        return value

    return check


def text(value: Any) -> str:
    """A non-empty string."""
    if not isinstance(value, str) or not value.strip():
        raise SettingsError("", f"must be a non-empty string, got {value!r}")
    return value


def optional(check: Callable[[Any], T]) -> Callable[[Any], T | None]:
    """None, or what ``check`` accepts."""
    return lambda value: None if value is None else check(value)


def vector(n: int, item: Callable[[Any], float], what: str) -> Callable[[Any], tuple]:
    """A sequence of ``n`` values each accepted by ``item`` (as a tuple); ``what`` names them."""

    def check(value):
        if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)) or len(value) != n:
            raise SettingsError("", f"must be a list of {n} numbers {what}, got {value!r}")
        out = []
        for i, v in enumerate(value):
            try:
                out.append(item(v))
            except SettingsError as e:
                raise SettingsError(f"[{i}]", e.message) from None
        return tuple(out)

    return check


def check_fields(obj, checks: dict[str, Callable[[Any], Any]]) -> None:
    """Run each field's checker on a frozen dataclass and store the canonical value; the error
    names the field."""
    for name, check in checks.items():
        try:
            value = check(getattr(obj, name))
        except SettingsError as e:
            index = e.path if e.path.startswith("[") else ""
            raise SettingsError(name + index, e.message) from None
        object.__setattr__(obj, name, value)


# -- the dict form ------------------------------------------------------------------------------

def _nested(cls) -> dict[str, type]:
    """The fields of dataclass ``cls`` that are settings dataclasses themselves, with their types."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)
            if isinstance(hints[f.name], type) and dataclasses.is_dataclass(hints[f.name])}


def to_dict(obj) -> dict:
    """The settings ``obj`` as plain dicts, lists, numbers and strings (None kept)."""

    def plain(value):
        if dataclasses.is_dataclass(value):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, (list, tuple)):
            return [plain(v) for v in value]
        return value

    return plain(obj)


def from_dict(cls: type[T], data: Any, path: str = "") -> T:
    """``cls`` with the fields ``data`` gives (a missing field keeps its default); unknown keys
    and bad values raise :class:`SettingsError` naming ``path.field``."""
    if dataclasses.is_dataclass(data) and isinstance(data, cls):
        return data
    if not isinstance(data, dict):
        raise SettingsError(path, f"must be a table, got {data!r}")
    known = [f.name for f in dataclasses.fields(cls) if f.init]
    unknown = sorted(set(data) - set(known))
    if unknown:
        prefix = f"{path}." if path else ""
        raise SettingsError("", f"unknown key {prefix}{unknown[0]} (allowed: {', '.join(sorted(known))})")
    nested = _nested(cls)
    values = {}
    for key, value in data.items():
        if key in nested:
            value = from_dict(nested[key], value, f"{path}.{key}" if path else key)
        values[key] = value
    try:
        return cls(**values)
    except SettingsError as e:
        raise e.within(path) from None


def toml_text(data: dict) -> str:
    """``data`` (a :func:`to_dict` form: tables, numbers, strings, booleans and lists of them or of
    tables) as a TOML document that ``tomllib`` reads back equal, but for None: TOML has no
    null, so a None is left out and reads back as the field's default (the same None for every
    optional field but ``MPCCConfig.tube``; keep settings with ``tube = None`` as JSON)."""
    lines: list[str] = []

    def scalar(value, key):
        if isinstance(value, bool):
            return "true" if value else "false"
        if isinstance(value, int):
            return str(value)
        if isinstance(value, float):
            if not math.isfinite(value):
                raise SettingsError(key, f"{value!r} cannot be written to TOML")
            return repr(value)
        if isinstance(value, str):
            return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(value, list) and not any(isinstance(v, dict) for v in value):
            return "[" + ", ".join(scalar(v, key) for v in value) + "]"
        raise SettingsError(key, f"{value!r} cannot be written to TOML")

    def table(data: dict, path: str) -> None:
        plain = {k: v for k, v in data.items()
                 if v is not None and not isinstance(v, dict) and not _table_array(v)}
        lines.extend(f"{k} = {scalar(v, f'{path}{k}')}" for k, v in plain.items())
        for k, v in data.items():
            if isinstance(v, dict):
                lines.extend(["", f"[{path}{k}]"])
                table(v, f"{path}{k}.")
            elif _table_array(v):
                for entry in v:
                    lines.extend(["", f"[[{path}{k}]]"])
                    table(entry, f"{path}{k}.")

    table(data, "")
    return "\n".join(lines).lstrip("\n") + "\n"


def _table_array(value) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def apply_changes(data: dict, changes: dict[str, Any]) -> dict:
    """A copy of the nested dict ``data`` with the dotted keys of ``changes`` (``"mpcc.solver"``)
    replaced; a key that ``data`` does not hold is an error."""
    out = copy.deepcopy(data)
    for key, value in changes.items():
        *tables, name = key.split(".")
        where = out
        for i, table in enumerate(tables):
            if not isinstance(where.get(table), dict):
                raise SettingsError("", f"unknown key {'.'.join(tables[:i + 1])}")
            where = where[table]
        if name not in where:
            raise SettingsError("", f"unknown key {key}")
        where[name] = to_dict(value) if dataclasses.is_dataclass(value) else value
    return out
