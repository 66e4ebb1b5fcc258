"""Scenarios: the track, its surface, the start, the length of the run, and controller settings.

Built in (see :data:`BUILTIN_SCENARIOS`): ``quick`` (one lap of the project's own ``kart`` track
at mu 1.2; the quick-start default), ``kart-multi`` (the same with the track's default surface
layout of slippery zones) and the paper's two scenarios
``single-surface`` and ``multi-surface`` (SPEC section 6, Oschersleben x 0.25), and
``multi-surface-10``: the multi-surface zones on each of 10 laps, where a controller that
remembers the slippery zones can brake for them from lap 2 on (:mod:`admpcc.grip`).

A custom scenario is a TOML file; every key is optional except ``track``::

    description = "free text"
    track = "kart"          # a track name, or a CSV path (relative to this file)
    scale = 1.0             # positions (and CSV widths) are multiplied by this
    half_width = 4.0        # metres centre line -> either edge; default: the CSV's widths
    vx0 = 10.0              # initial speed, m/s, at theta = 0 on the centre line
    laps = 1
    dt = 0.05               # control period, s

    [surface]               # default: the track's NAME.surface.toml, else mu 1.2 everywhere
    mu = 1.2                # peak friction outside the zones
    [[surface.zones]]       # per lap, must not overlap, do not wrap over the start line
    start_m = 250.0         # metres along the (scaled) centre line ...
    end_m = 300.0
    mu = 0.75
    [[surface.zones]]
    start_frac = 0.8        # ... or fractions of the lap length
    end_frac = 0.9
    mu = 0.7

    [controller]            # admpcc.controllers.ControllerSettings
    mu = 0.7                # peak friction mpcc and diff-mpcc plan with (default: eta_gt's 1.2)
    [controller.mpcc]       # any field of admpcc.mpcc.MPCCConfig
    solver = "ipopt"        # or "fatrop" (default: admpcc.defaults.SOLVER)
    T_h = 20                # MPCC horizon, stages
    q = [2.0, 800.0, 300.0]  # q_c, q_l, q_v of mpcc and a-mpcc (default: admpcc.defaults.Q0)
    [controller.mhe]        # any field of admpcc.estimation.MHEConfig (a-mpcc, ad-mpcc)
    T = 10                  # window length, samples
    prior = "paper"         # its centre: "paper" (eta_gt), "identified" or "map"
    [controller.grip]       # any field of admpcc.grip.GripSettings (a-mpcc, ad-mpcc)
    mode = "map"            # a friction map (default) or "none" (the paper's)
    margin = 1.0            # the map's cautious value: mean - margin x its standard error
    [controller.paiml]      # admpcc.paiml.PaimlSettings (diff-mpcc, ad-mpcc)
    model = "models/mine"   # model folder (default: the paper model on its track, else any-track)
    q_period = 1            # control steps between two predictions of q

The MPCC's stage is the control period: ``controller.mpcc.dt`` is always ``dt`` (a file that sets
it to anything else is refused). A track's surface layout file (``tracks/kart.surface.toml``) has
the same ``[surface]`` table; its metre zones refer to the unscaled track and are scaled with it.
Unknown keys and bad values raise :class:`ScenarioError` naming the file and the field.

:meth:`Scenario.to_dict` gives the scenario as the document it is read from (every setting
written out), :func:`parse_scenario` reads it back to an equal scenario, and
:meth:`Scenario.with_changes` applies dotted changes (``{"controller.mpcc.solver": "ipopt"}``),
checked as a file's: what ``admpcc race``'s options and a planned race's spec change.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from . import settings as check
from . import tracks
from .controllers.settings import ControllerSettings
from .defaults import DT, MHE_MULTI, MHE_SINGLE, MU_GT


class ScenarioError(ValueError):
    """An invalid scenario; the message names the source and the field."""


@dataclass(frozen=True)
class SurfaceZone:
    """A stretch of the lap with its own peak friction; ``unit``: ``"m"`` or ``"frac"`` of a lap."""

    start: float
    end: float
    mu: float
    unit: str = "m"

    def to_dict(self) -> dict:
        """The zone as a ``[[surface.zones]]`` table."""
        suffix = "_m" if self.unit == "m" else "_frac"
        return {f"start{suffix}": self.start, f"end{suffix}": self.end, "mu": self.mu}


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run: where, on which surface, from which speed, for how long, and how the
    controller is set up.

    ``track`` is a name or an absolute path (relative paths of a file are resolved on load);
    ``half_width`` None means the CSV's widths (times ``scale``); ``mu`` holds outside ``zones``;
    ``vx0`` in m/s, ``dt`` (the control period) in s, and the MPCC's stage length
    (``controller.mpcc.dt``) is set to it; ``source`` is where it came from, for messages.
    """

    name: str
    track: str
    scale: float = 1.0
    half_width: float | None = None
    mu: float = MU_GT
    zones: tuple[SurfaceZone, ...] = ()
    vx0: float = 10.0
    laps: int = 1
    dt: float = DT
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    description: str = ""
    source: str = field(default="built-in", compare=False)

    def __post_init__(self):
        if self.controller.mpcc.dt != self.dt:
            mpcc = dataclasses.replace(self.controller.mpcc, dt=self.dt)
            object.__setattr__(self, "controller", dataclasses.replace(self.controller, mpcc=mpcc))

    def zones_m(self, track_length: float) -> tuple[tuple[float, float, float], ...]:
        """The zones as sorted ``(start_m, end_m, mu)`` on a lap of ``track_length`` metres.

        Fractions are multiplied by the length.  A metre zone that runs past the end of the lap
        is cut there (the simulator's spline length differs from a hand-measured one by
        centimetres); one that starts beyond it is an error.
        """
        if not track_length > 0:
            raise ScenarioError(f"{self.source}: track length must be > 0, got {track_length}")
        out = []
        for i, zone in enumerate(self.zones):
            factor = track_length if zone.unit == "frac" else 1.0
            start, end = zone.start * factor, min(zone.end * factor, track_length)
            if start >= track_length:
                raise ScenarioError(
                    f"{self.source}: surface.zones[{i}]: starts at {start:g} m, beyond the end "
                    f"of the lap ({track_length:g} m)"
                )
            out.append((start, end, zone.mu))
        out.sort()
        for (s0, e0, _), (s1, _, _) in zip(out, out[1:]):
            if s1 < e0:
                raise ScenarioError(
                    f"{self.source}: surface.zones: [{s0:g}, {e0:g}] m and the zone starting at "
                    f"{s1:g} m overlap on a lap of {track_length:g} m"
                )
        return tuple(out)

    def to_dict(self) -> dict:
        """The scenario as the document :func:`parse_scenario` reads, every setting written out
        (JSON-ready; None where a field is unset; the MPCC's stage length is ``dt``): what labels,
        models and studies record."""
        controller = check.to_dict(self.controller)
        del controller["mpcc"]["dt"]  # the scenario's dt, written once
        return {"name": self.name, "description": self.description, "track": self.track, "scale": self.scale,
                "half_width": self.half_width, "vx0": self.vx0, "laps": self.laps, "dt": self.dt,
                "surface": {"mu": self.mu, "zones": [z.to_dict() for z in self.zones]}, "controller": controller}

    @classmethod
    def from_dict(cls, doc: dict, source: str = "a scenario dict") -> Scenario:
        """The scenario :meth:`to_dict` wrote (:func:`parse_scenario` of it)."""
        return parse_scenario(doc, doc.get("name", "scenario"), source)

    def to_toml(self) -> str:
        """:meth:`to_dict` as a scenario file (:func:`admpcc.settings.toml_text`)."""
        return check.toml_text(self.to_dict())

    def with_changes(self, changes: dict[str, Any]) -> Scenario:
        """This scenario with the document's dotted keys ``changes`` replaced (``"laps"``,
        ``"controller.mpcc.solver"``, ``"surface.zones"``), checked as a file is."""
        try:
            doc = check.apply_changes(self.to_dict(), changes)
        except check.SettingsError as e:
            raise ScenarioError(f"{self.source}: {e}") from None
        return parse_scenario(doc, self.name, self.source)


# -- parsing ---------------------------------------------------------------------------------------

_TOP_KEYS = {"name", "description", "track", "scale", "half_width", "vx0", "laps", "dt", "surface",
             "controller"}


def zone_tables(zones) -> list[dict]:
    """``[[surface.zones]]`` tables of ``(start_m, end_m, mu)`` triples."""
    return [{"start_m": float(a), "end_m": float(b), "mu": float(mu)} for a, b, mu in zones]


def _value(where: str, key: str, value: Any, rule: Callable[[Any], Any]):
    """``rule(value)``, or :class:`ScenarioError` naming ``where`` and the field ``key``."""
    try:
        return rule(value)
    except check.SettingsError as e:
        raise ScenarioError(f"{where}: {key}{e.path}: {e.message}") from None


def _table(where: str, key: str, value: Any, allowed: set[str]) -> dict:
    if not isinstance(value, dict):
        raise ScenarioError(f"{where}: {key}: must be a table, got {value!r}")
    unknown = sorted(set(value) - allowed)
    if unknown:
        prefix = f"{key}." if key else ""
        raise ScenarioError(f"{where}: unknown key {prefix}{unknown[0]} (allowed: {', '.join(sorted(allowed))})")
    return value


def parse_surface(data: Any, where: str, metre_scale: float = 1.0) -> tuple[float, tuple[SurfaceZone, ...]]:
    """``(default mu, zones)`` of a ``[surface]`` table; metre zones are times ``metre_scale``."""
    table = _table(where, "surface", data, {"mu", "zones"})
    mu = _value(where, "surface.mu", table.get("mu", MU_GT), check.friction)
    raw = table.get("zones", [])
    if not isinstance(raw, list):
        raise ScenarioError(f"{where}: surface.zones: must be an array of tables, got {raw!r}")
    zones = []
    for i, entry in enumerate(raw):
        key = f"surface.zones[{i}]"
        zone = _table(where, key, entry, {"start_m", "end_m", "start_frac", "end_frac", "mu"})
        metres, fracs = {"start_m", "end_m"} & set(zone), {"start_frac", "end_frac"} & set(zone)
        if (metres and fracs) or len(metres | fracs) != 2:
            raise ScenarioError(f"{where}: {key}: needs start_m and end_m, or start_frac and end_frac")
        unit, hi = ("m", math.inf) if metres else ("frac", 1.0)
        suffix = "_m" if metres else "_frac"
        start = _value(where, f"{key}.start{suffix}", zone[f"start{suffix}"], check.number(0.0, hi))
        end = _value(where, f"{key}.end{suffix}", zone[f"end{suffix}"], check.number(0.0, hi))
        if end <= start:
            raise ScenarioError(f"{where}: {key}.end{suffix}: must be greater than start ({start:g}), got {end:g}")
        factor = metre_scale if unit == "m" else 1.0
        mu_zone = _value(where, f"{key}.mu", zone.get("mu"), check.friction)
        zones.append(SurfaceZone(start * factor, end * factor, mu_zone, unit))
    # Zones of one unit can be checked now; mixed units only once the lap length is known.
    for unit in ("m", "frac"):
        same = sorted((z.start, z.end) for z in zones if z.unit == unit)
        for (s0, e0), (s1, e1) in zip(same, same[1:]):
            if s1 < e0:
                raise ScenarioError(f"{where}: surface.zones: zones [{s0:g}, {e0:g}] and [{s1:g}, {e1:g}] overlap")
    return mu, tuple(zones)


def _parse_controller(data: Any, where: str, dt: float, base_dir: Path | None) -> ControllerSettings:
    table = _table(where, "controller", data, {f.name for f in dataclasses.fields(ControllerSettings)})
    mpcc = table.get("mpcc")
    if isinstance(mpcc, dict) and "dt" in mpcc and mpcc["dt"] != dt:
        raise ScenarioError(f"{where}: controller.mpcc.dt: the MPCC's stage is the control period, set it with "
                            f"dt ({dt:g} s), got {mpcc['dt']!r}")
    paiml = table.get("paiml")
    if isinstance(paiml, dict) and isinstance(paiml.get("model"), str) and paiml["model"].strip() and base_dir:
        model = str((base_dir / Path(paiml["model"]).expanduser()).resolve())
        table = {**table, "paiml": {**paiml, "model": model}}
    if isinstance(table.get("tuned"), str) and table["tuned"].strip():
        table = _with_tuned(table, base_dir)
    try:
        return check.from_dict(ControllerSettings, table, "controller")
    except check.SettingsError as e:
        raise ScenarioError(f"{where}: {e}") from None


def _with_tuned(table: dict, base_dir: Path | None) -> dict:
    """The ``[controller]`` table over the one of the settings file it names in ``tuned``."""
    path = Path(table["tuned"]).expanduser()
    path = (base_dir / path).resolve() if base_dir is not None and not path.is_absolute() else path.resolve()
    doc = _read_toml(path)
    _table(str(path), "", doc, {"controller"})
    fields = {f.name for f in dataclasses.fields(ControllerSettings)}
    tuned = _table(str(path), "controller", doc.get("controller", {}), fields)
    merged = {k: v for k, v in tuned.items() if k != "tuned"}
    for key, value in table.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
    merged["tuned"] = str(path)
    return merged


def tuned_changes(path) -> dict:
    """The dotted changes (:meth:`Scenario.with_changes`) that give a scenario the settings of the
    file ``path`` (``admpcc tune``'s ``best.toml``), and name it in ``controller.tuned``."""
    path = Path(path).expanduser().resolve()
    doc = _read_toml(path)
    _table(str(path), "", doc, {"controller"})
    out: dict = {"controller.tuned": str(path)}

    def walk(table: dict, prefix: str) -> None:
        for key, value in table.items():
            if isinstance(value, dict):
                walk(value, f"{prefix}{key}.")
            elif key != "tuned":
                out[f"{prefix}{key}"] = value

    walk(doc.get("controller", {}), "controller.")
    return out


def parse_scenario(data: dict, name: str, source: str, base_dir: Path | None = None) -> Scenario:
    """A :class:`Scenario` from a parsed TOML document; ``source`` prefixes every error message.

    A relative track path is taken relative to ``base_dir`` (the scenario file's folder), and so
    is ``controller.paiml.model``; the document's ``name`` (if any) replaces ``name``.
    """
    where = source
    table = _table(where, "", data, _TOP_KEYS)
    track = table.get("track")
    if not isinstance(track, str) or not track.strip():
        raise ScenarioError(f"{where}: track: must be a track name or CSV path, got {track!r}")
    if tracks.is_track_path(track) and base_dir is not None:
        track = str((base_dir / Path(track).expanduser()).resolve())
    scale = _value(where, "scale", table.get("scale", 1.0), check.positive)
    half_width = _value(where, "half_width", table.get("half_width"), check.optional(check.positive))
    for key in ("description", "name"):
        if not isinstance(table.get(key, ""), str):
            raise ScenarioError(f"{where}: {key}: must be a string, got {table[key]!r}")
    if "surface" in table:
        mu, zones = parse_surface(table["surface"], where)
    else:
        mu, zones = _track_default_surface(track, scale)
    dt = _value(where, "dt", table.get("dt", DT), check.number(0.0, 1.0, lo_open=True))
    return Scenario(
        name=table.get("name") or name,
        track=track,
        scale=scale,
        half_width=half_width,
        mu=mu,
        zones=zones,
        vx0=_value(where, "vx0", table.get("vx0", 10.0), check.number(0.0, 100.0)),
        laps=_value(where, "laps", table.get("laps", 1), check.integer()),
        dt=dt,
        controller=_parse_controller(table.get("controller", {}), where, dt, base_dir),
        description=table.get("description", ""),
        source=source,
    )


def _track_default_surface(track: str, scale: float) -> tuple[float, tuple[SurfaceZone, ...]]:
    """The track's own surface layout if it has one, else ``mu = 1.2`` everywhere.

    A track that does not resolve (not fetched yet) has no layout file here either; running
    the scenario reports the missing track with the fetch command, so loading stays possible.
    """
    try:
        layout = tracks.surface_layout_path(track)
    except tracks.TrackNotFoundError:
        layout = None
    if layout is None:
        return MU_GT, ()
    data = _read_toml(layout)
    _table(str(layout), "", data, {"surface"})
    return parse_surface(data.get("surface", {}), str(layout), metre_scale=scale)


def _read_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ScenarioError(f"{path}: file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None


# -- built-ins -------------------------------------------------------------------------------------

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
