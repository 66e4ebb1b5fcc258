"""Checks of a scenario's fields (:mod:`admpcc.scenarios`): each takes where the value came from
and its dotted field name, and raises :class:`ScenarioError` naming both."""

from __future__ import annotations

import math
from typing import Any

#: Peak friction the tyre model is parametrised for (SPEC section 1 uses 0.5 ... 1.3); 2 leaves
#: room for experiments while catching a percentage typed as a number.
MU_RANGE = (0.0, 2.0)


class ScenarioError(ValueError):
    """An invalid scenario; the message names the source and the field."""


def fail(where: str, key: str, message: str) -> ScenarioError:
    return ScenarioError(f"{where}: {key}: {message}" if key else f"{where}: {message}")


def number(where: str, key: str, value: Any, lo: float, hi: float, lo_open: bool) -> float:
    if value is None:
        raise fail(where, key, "is missing")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise fail(where, key, f"must be a number, got {value!r}")
    if (value <= lo if lo_open else value < lo) or value > hi:
        if math.isinf(hi):
            wanted = f"be {'>' if lo_open else '>='} {lo:g}"
        else:
            wanted = f"lie in {'(' if lo_open else '['}{lo:g}, {hi:g}]"
        raise fail(where, key, f"must {wanted}, got {value!r}")
    return float(value)


def positive(where: str, key: str, value: Any, hi: float = math.inf) -> float:
    return number(where, key, value, 0.0, hi, lo_open=True)


def friction(where: str, key: str, value: Any) -> float:
    return number(where, key, value, *MU_RANGE, lo_open=True)


def positive_int(where: str, key: str, value: Any, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        kind = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
        raise fail(where, key, f"must be {kind}, got {value!r}")
    return value


def table(where: str, key: str, value: Any, allowed: set[str]) -> dict:
    if not isinstance(value, dict):
        raise fail(where, key, f"must be a table, got {value!r}")
    unknown = sorted(set(value) - allowed)
    if unknown:
        prefix = f"{key}." if key else ""
        raise ScenarioError(
            f"{where}: unknown key {prefix}{unknown[0]} (allowed: {', '.join(sorted(allowed))})"
        )
    return value
