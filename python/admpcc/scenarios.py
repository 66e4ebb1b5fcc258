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

    [controller]
    solver = "ipopt"        # or "fatrop" (default: admpcc.defaults.SOLVER)
    T_h = 20                # MPCC horizon, stages
    q = [2.0, 800.0, 300.0]  # q_c, q_l, q_v (default: admpcc.defaults.Q0)
    model = "models/mine"   # PaIML model folder of diff-mpcc and ad-mpcc (default: the paper model
                            # on its track, the any-track model elsewhere)
    q_period = 1            # control steps between two predictions of q
    mu = 0.7                # peak friction mpcc and diff-mpcc plan with (default: eta_gt's 1.2)
    grip = "map"            # a-mpcc, ad-mpcc: a friction map (admpcc.grip, default) or "none" (the paper's)
    grip_margin = 1.0       # the map's cautious value: mean - grip_margin x its standard error
    [controller.mhe]
    T = 10                  # window length, samples
    c = 0.8                 # forgetting factor
    sigma = 1.0             # weight of the prior
    prior = "paper"         # its centre: "paper" (eta_gt), "identified" or "map" (admpcc.estimation)

A track's surface layout file (``tracks/kart.surface.toml``) has the same ``[surface]`` table;
its metre zones refer to the unscaled track and are scaled with it.  Unknown keys and bad values
raise :class:`ScenarioError` naming the file and the field.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import tracks
from .defaults import DT, GRIP, GRIPS, MHE_MULTI, MHE_PRIORS, MHE_SINGLE, Q0, SOLVER, SOLVERS, T_H
from .defaults import MU_GT as DEFAULT_MU
from . import scenario_fields as fields
from .scenario_fields import ScenarioError



@dataclass(frozen=True)
class SurfaceZone:
    """A stretch of the lap with its own peak friction; ``unit``: ``"m"`` or ``"frac"`` of a lap."""

    start: float
    end: float
    mu: float
    unit: str = "m"


@dataclass(frozen=True)
class MheSettings:
    """MHE window ``T`` (samples), forgetting factor ``c`` and prior weight ``sigma`` (SPEC 4)."""

    T: int = MHE_SINGLE["T"]
    c: float = MHE_SINGLE["c"]
    sigma: float = MHE_SINGLE["sigma"]
    prior: str = "paper"


@dataclass(frozen=True)
class ControllerSettings:
    """MPCC solver (``ipopt`` or ``fatrop``), horizon ``T_h`` (stages), ``q = (q_c, q_l, q_v)``
    (the fixed weights of ``mpcc`` and ``a-mpcc``), the MHE's settings, and for the learned
    controllers the PaIML ``model`` folder (``None``: the track's shipped one,
    :func:`admpcc.paiml.model_for_track`) and ``q_period``, the control steps between two
    predictions of ``q``; ``mu``, the peak friction whose ``eta(mu)`` the fixed-``eta``
    controllers (``mpcc``, ``diff-mpcc``) plan with (``None``: SPEC's ``eta_gt``, mu 1.2, the
    paper's choice); ``grip`` and ``grip_margin``, the adaptive
    controllers' friction map (:data:`admpcc.defaults.GRIPS`,
    :attr:`admpcc.grip.GripSettings.margin`)."""

    solver: str = SOLVER
    T_h: int = T_H
    q: tuple[float, float, float] = Q0
    mhe: MheSettings = field(default_factory=MheSettings)
    model: str | None = None
    q_period: int = 1
    mu: float | None = None
    grip: str = GRIP
    grip_margin: float = 1.0


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run: where, on which surface, from which speed, for how long.

    ``track`` is a name or an absolute path (relative paths of a file are resolved on load);
    ``half_width`` None means the CSV's widths (times ``scale``); ``mu`` holds outside ``zones``;
    ``vx0`` in m/s, ``dt`` in s; ``source`` is where it came from, for messages.
    """

    name: str
    track: str
    scale: float = 1.0
    half_width: float | None = None
    mu: float = DEFAULT_MU
    zones: tuple[SurfaceZone, ...] = ()
    vx0: float = 10.0
    laps: int = 1
    dt: float = DT
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    description: str = ""
    source: str = "built-in"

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


# -- parsing ---------------------------------------------------------------------------------------

_TOP_KEYS = {"description", "track", "scale", "half_width", "vx0", "laps", "dt", "surface",
             "controller"}


def parse_surface(
    data: Any, where: str, metre_scale: float = 1.0
) -> tuple[float, tuple[SurfaceZone, ...]]:
    """``(default mu, zones)`` of a ``[surface]`` table; metre zones are times ``metre_scale``."""
    table = fields.table(where, "surface", data, {"mu", "zones"})
    mu = fields.friction(where, "surface.mu", table.get("mu", DEFAULT_MU))
    raw = table.get("zones", [])
    if not isinstance(raw, list):
        raise fields.fail(where, "surface.zones", f"must be an array of tables, got {raw!r}")
    zones = []
    for i, entry in enumerate(raw):
        key = f"surface.zones[{i}]"
        zone = fields.table(where, key, entry, {"start_m", "end_m", "start_frac", "end_frac", "mu"})
        metres, fracs = {"start_m", "end_m"} & set(zone), {"start_frac", "end_frac"} & set(zone)
        if (metres and fracs) or len(metres | fracs) != 2:
            raise fields.fail(where, key, "needs start_m and end_m, or start_frac and end_frac")
        unit, hi = ("m", math.inf) if metres else ("frac", 1.0)
        suffix = "_m" if metres else "_frac"
        start = fields.number(where, f"{key}.start{suffix}", zone[f"start{suffix}"], 0.0, hi, False)
        end = fields.number(where, f"{key}.end{suffix}", zone[f"end{suffix}"], 0.0, hi, False)
        if end <= start:
            message = f"must be greater than start ({start:g}), got {end:g}"
            raise fields.fail(where, f"{key}.end{suffix}", message)
        factor = metre_scale if unit == "m" else 1.0
        mu_zone = fields.friction(where, f"{key}.mu", zone.get("mu"))
        zones.append(SurfaceZone(start * factor, end * factor, mu_zone, unit))
    # Zones of one unit can be checked now; mixed units only once the lap length is known.
    for unit in ("m", "frac"):
        same = sorted((z.start, z.end) for z in zones if z.unit == unit)
        for (s0, e0), (s1, e1) in zip(same, same[1:]):
            if s1 < e0:
                message = f"zones [{s0:g}, {e0:g}] and [{s1:g}, {e1:g}] overlap"
                raise fields.fail(where, "surface.zones", message)
    return mu, tuple(zones)


def _parse_controller(data: Any, where: str, base_dir: Path | None = None) -> ControllerSettings:
    table = fields.table(where, "controller", data, {"solver", "T_h", "q", "mhe", "model", "q_period", "mu",
                                                "grip", "grip_margin"})
    default = ControllerSettings()
    solver = table.get("solver", default.solver)
    if solver not in SOLVERS:
        message = f"must be one of {', '.join(SOLVERS)}, got {solver!r}"
        raise fields.fail(where, "controller.solver", message)
    q = table.get("q", list(default.q))
    if not isinstance(q, list) or len(q) != 3:
        message = f"must be a list of 3 numbers [q_c, q_l, q_v], got {q!r}"
        raise fields.fail(where, "controller.q", message)
    mhe = fields.table(where, "controller.mhe", table.get("mhe", {}), {"T", "c", "sigma", "prior"})
    for key, value, allowed in (("grip", table.get("grip", default.grip), GRIPS),
                                ("mhe.prior", mhe.get("prior", default.mhe.prior), MHE_PRIORS)):
        if value not in allowed:
            raise fields.fail(where, f"controller.{key}", f"must be one of {', '.join(allowed)}, got {value!r}")
    if mhe.get("prior") == "map" and table.get("grip") != "map":
        raise fields.fail(where, "controller.mhe.prior", "'map' needs controller.grip = \"map\"")
    model = table.get("model")
    if model is not None and (not isinstance(model, str) or not model.strip()):
        raise fields.fail(where, "controller.model", f"must be a model folder, got {model!r}")
    if model is not None and base_dir is not None:
        model = str((base_dir / Path(model).expanduser()).resolve())
    mu = table.get("mu")
    return ControllerSettings(
        mu=None if mu is None else fields.friction(where, "controller.mu", mu),
        grip=table.get("grip", default.grip),
        grip_margin=fields.number(where, "controller.grip_margin", table.get("grip_margin", default.grip_margin),
                            0.0, math.inf, lo_open=False),
        model=model,
        q_period=fields.positive_int(where, "controller.q_period", table.get("q_period", 1)),
        solver=solver,
        T_h=fields.positive_int(where, "controller.T_h", table.get("T_h", default.T_h)),
        q=tuple(fields.positive(where, f"controller.q[{i}]", v) for i, v in enumerate(q)),
        mhe=MheSettings(
            # The MHE sums residuals tau = 1 .. T-1, so it needs two samples at least.
            T=fields.positive_int(where, "controller.mhe.T", mhe.get("T", default.mhe.T), minimum=2),
            c=fields.number(where, "controller.mhe.c", mhe.get("c", default.mhe.c), 0.0, 1.0, True),
            sigma=fields.number(
                where, "controller.mhe.sigma", mhe.get("sigma", default.mhe.sigma),
                0.0, math.inf, lo_open=False,
            ),
            prior=mhe.get("prior", default.mhe.prior),
        ),
    )


def parse_scenario(data: dict, name: str, source: str, base_dir: Path | None = None) -> Scenario:
    """A :class:`Scenario` from a parsed TOML document; ``source`` prefixes every error message.

    A relative track path is taken relative to ``base_dir`` (the scenario file's folder).
    """
    where = source
    table = fields.table(where, "", data, _TOP_KEYS)
    track = table.get("track")
    if not isinstance(track, str) or not track.strip():
        raise fields.fail(where, "track", f"must be a track name or CSV path, got {track!r}")
    if tracks.is_track_path(track) and base_dir is not None:
        track = str((base_dir / Path(track).expanduser()).resolve())
    scale = fields.positive(where, "scale", table.get("scale", 1.0))
    half_width = table.get("half_width")
    if half_width is not None:
        half_width = fields.positive(where, "half_width", half_width)
    description = table.get("description", "")
    if not isinstance(description, str):
        raise fields.fail(where, "description", f"must be a string, got {description!r}")

    if "surface" in table:
        mu, zones = parse_surface(table["surface"], where)
    else:
        mu, zones = _track_default_surface(track, scale)
    return Scenario(
        name=name,
        track=track,
        scale=scale,
        half_width=half_width,
        mu=mu,
        zones=zones,
        vx0=fields.number(where, "vx0", table.get("vx0", 10.0), 0.0, 100.0, lo_open=False),
        laps=fields.positive_int(where, "laps", table.get("laps", 1)),
        dt=fields.positive(where, "dt", table.get("dt", DT), hi=1.0),
        controller=_parse_controller(table.get("controller", {}), where, base_dir),
        description=description,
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
        return DEFAULT_MU, ()
    data = _read_toml(layout)
    fields.table(str(layout), "", data, {"surface"})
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
