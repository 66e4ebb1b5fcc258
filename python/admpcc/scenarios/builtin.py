"""The built-in scenarios (:data:`BUILTIN_SCENARIOS`), and loading a scenario by name or file,
with the overrides of ``admpcc race``'s options and of planned races (:func:`load_with`)."""

from __future__ import annotations

import os
from pathlib import Path

from ..defaults import DT, MHE_MULTI, MHE_SINGLE
from .scenario import Scenario, ScenarioError, _read_toml, parse_scenario, zone_tables

_PAPER = {"track": "Oschersleben", "scale": 0.25, "half_width": 4.0, "dt": DT}
# SPEC §4's MHE defaults (T, c, sigma) for one surface and for several.
_MHE_SINGLE = {"controller": {"mhe": dict(MHE_SINGLE)}}
_MHE_MULTI = {"controller": {"mhe": dict(MHE_MULTI)}}

#: The built-in scenarios as TOML-shaped documents, validated by the same parser as files.
BUILTIN_SCENARIOS: dict[str, dict] = {
    "quick": {
        "description": "Quick start: one lap of the project's kart track, mu 1.2 everywhere",
        "track": "kart",
        "vx0": 8.0,
        "laps": 1,
        "surface": {"mu": 1.2},
        **_MHE_SINGLE,
    },
    "kart-multi": {
        "description": "One lap of the kart track with its default slippery zones",
        "track": "kart",
        "vx0": 8.0,
        "laps": 1,
        **_MHE_MULTI,
    },
    "single-surface": {
        **_PAPER,
        "description": "Paper scenario: Oschersleben x 0.25, mu 1.2 everywhere, 10 laps",
        "vx0": 10.0,
        "laps": 10,
        "surface": {"mu": 1.2},
        **_MHE_SINGLE,
    },
    "multi-surface": {
        **_PAPER,
        "description": "Paper scenario: Oschersleben x 0.25 with two slippery zones, 1 lap",
        "vx0": 12.0,
        "laps": 1,
        "surface": {
            "mu": 1.2,
            "zones": [
                {"start_m": 250.0, "end_m": 300.0, "mu": 0.75},
                {"start_m": 750.0, "end_m": 850.0, "mu": 0.70},
            ],
        },
        **_MHE_MULTI,
    },
}
BUILTIN_SCENARIOS["multi-surface-10"] = {
    **BUILTIN_SCENARIOS["multi-surface"],
    "description": "The paper's multi-surface zones on every lap of 10 (grip memory, admpcc.grip)",
    "laps": 10,
}


OVERRIDES = {"track": "track", "scale": "scale", "laps": "laps", "solver": "controller.mpcc.solver",
             "model": "controller.paiml.model", "grip": "controller.grip.mode",
             "mhe_prior": "controller.mhe.prior", "zones": "surface.zones"}
"""What ``admpcc race``'s options and a planned race's spec (:mod:`admpcc.runs`) may change in
a scenario, by their name there, and the field each sets (``zones``: ``(start_m, end_m, mu)``)."""


def load_with(name_or_file: str | os.PathLike, **overrides) -> Scenario:
    """:func:`load_scenario` with the :data:`OVERRIDES` given (None leaves a field as it is)."""
    scenario = load_scenario(name_or_file)
    unknown = sorted(set(overrides) - set(OVERRIDES))
    if unknown:
        raise ScenarioError(f"unknown override {unknown[0]} (allowed: {', '.join(OVERRIDES)})")
    changes = {OVERRIDES[k]: (zone_tables(v) if k == "zones" else v) for k, v in overrides.items() if v is not None}
    return scenario.with_changes(changes) if changes else scenario


def load_scenario(name_or_file: str | os.PathLike) -> Scenario:
    """A built-in scenario by name, or one read from a TOML file."""
    if isinstance(name_or_file, str) and name_or_file in BUILTIN_SCENARIOS:
        return parse_scenario(
            BUILTIN_SCENARIOS[name_or_file], name_or_file, f"built-in scenario {name_or_file!r}"
        )
    path = Path(name_or_file).expanduser()
    if path.suffix != ".toml" and not path.is_file():
        raise ScenarioError(
            f"unknown scenario {str(name_or_file)!r}: not a built-in "
            f"({', '.join(BUILTIN_SCENARIOS)}) and not a .toml file"
        )
    return parse_scenario(_read_toml(path), path.stem, str(path), base_dir=path.parent)
