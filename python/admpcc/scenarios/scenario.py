"""The scenario (:class:`Scenario`) and how it is read from a TOML document (:func:`parse_scenario`);
the file format is the package's docstring (:mod:`admpcc.scenarios`)."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from .. import settings as check
from .. import tracks
from ..controllers.settings import ControllerSettings
from ..defaults import DT, MU_GT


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
class SurfaceChange:
    """From lap ``lap`` (1 is the first) on, the surface is ``mu`` with ``zones``: grip that
    changes between laps (a zone that appears, dries or moves)."""

    lap: int
    mu: float
    zones: tuple[SurfaceZone, ...] = ()

    def to_dict(self) -> dict:
        """The change as a ``[[surface.changes]]`` table."""
        return {"lap": self.lap, "mu": self.mu, "zones": [z.to_dict() for z in self.zones]}


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run: where, on which surface, from which speed, for how long, and how the
    controller is set up.

    ``track`` is a name or an absolute path (relative paths of a file are resolved on load);
    ``half_width`` None means the CSV's widths (times ``scale``); ``mu`` holds outside ``zones``
    until the first of ``surface_changes`` (:class:`SurfaceChange`, by lap);
    ``vx0`` in m/s, ``dt`` (the control period) in s, and the MPCC's stage length
    (``controller.mpcc.dt``) is set to it; ``source`` is where it came from, for messages.
    """

    name: str
    track: str
    scale: float = 1.0
    half_width: float | None = None
    mu: float = MU_GT
    zones: tuple[SurfaceZone, ...] = ()
    surface_changes: tuple[SurfaceChange, ...] = ()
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

    def surface_on_lap(self, lap: int, track_length: float) -> tuple[float, tuple[tuple[float, float, float], ...]]:
        """``(mu, zones as zones_m gives them)`` of the surface on lap ``lap`` (1 is the first)."""
        change = next((c for c in reversed(self.surface_changes) if c.lap <= lap), None)
        if change is None:
            return self.mu, self.zones_m(track_length)
        return change.mu, self.zones_m(track_length, change.zones)

    def zones_m(self, track_length: float, zones=None) -> tuple[tuple[float, float, float], ...]:
        """The zones (default the scenario's first surface's) as sorted ``(start_m, end_m, mu)`` on
        a lap of ``track_length`` metres.

        Fractions are multiplied by the length.  A metre zone that runs past the end of the lap
        is cut there (the simulator's spline length differs from a hand-measured one by
        centimetres); one that starts beyond it is an error.
        """
        if not track_length > 0:
            raise ScenarioError(f"{self.source}: track length must be > 0, got {track_length}")
        out = []
        for i, zone in enumerate(self.zones if zones is None else zones):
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
                "surface": {"mu": self.mu, "zones": [z.to_dict() for z in self.zones],
                            # only where there are any: documents recorded before them stay equal
                            **({"changes": [c.to_dict() for c in self.surface_changes]} if self.surface_changes else {})},
                "controller": controller}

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
        doc = self.to_dict()
        doc["surface"].setdefault("changes", [])  # settable though to_dict leaves it out when empty
        try:
            doc = check.apply_changes(doc, changes)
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
    return mu, _zones(table.get("zones", []), where, "surface.zones", metre_scale)


def _zones(raw: Any, where: str, name: str, metre_scale: float) -> tuple[SurfaceZone, ...]:
    if not isinstance(raw, list):
        raise ScenarioError(f"{where}: {name}: must be an array of tables, got {raw!r}")
    zones = []
    for i, entry in enumerate(raw):
        key = f"{name}[{i}]"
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
                raise ScenarioError(f"{where}: {name}: zones [{s0:g}, {e0:g}] and [{s1:g}, {e1:g}] overlap")
    return tuple(zones)


def _surface_changes(raw: Any, where: str, laps: int, mu: float) -> tuple[SurfaceChange, ...]:
    """``[[surface.changes]]``: from lap ``lap`` on (2 to the race's laps, increasing), the
    surface is ``mu`` (default the scenario's) with ``zones`` (default none)."""
    if not isinstance(raw, list):
        raise ScenarioError(f"{where}: surface.changes: must be an array of tables, got {raw!r}")
    out: list[SurfaceChange] = []
    for i, entry in enumerate(raw):
        key = f"surface.changes[{i}]"
        change = _table(where, key, entry, {"lap", "mu", "zones"})
        first = out[-1].lap + 1 if out else 2
        lap = _value(where, f"{key}.lap", change.get("lap"), check.integer())
        if not first <= lap <= max(laps, first):
            raise ScenarioError(f"{where}: {key}.lap: must be from {first} to the race's {laps} laps, got {lap}")
        out.append(SurfaceChange(lap, _value(where, f"{key}.mu", change.get("mu", mu), check.friction),
                                 _zones(change.get("zones", []), where, f"{key}.zones", 1.0)))
    return tuple(out)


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
    surface, changes = table.get("surface"), []
    if isinstance(surface, dict) and "changes" in surface:
        surface = dict(surface)
        changes = surface.pop("changes")
    if surface is not None:
        mu, zones = parse_surface(surface, where)
    else:
        mu, zones = _track_default_surface(track, scale)
    laps = _value(where, "laps", table.get("laps", 1), check.integer())
    dt = _value(where, "dt", table.get("dt", DT), check.number(0.0, 1.0, lo_open=True))
    return Scenario(
        name=table.get("name") or name,
        track=track,
        scale=scale,
        half_width=half_width,
        mu=mu,
        zones=zones,
        surface_changes=_surface_changes(changes, where, laps, mu),
        vx0=_value(where, "vx0", table.get("vx0", 10.0), check.number(0.0, 100.0)),
        laps=laps,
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
