"""Settings of the racing environments and the options of one ``reset``.

:class:`RaceSettings` configures :class:`admpcc.gym.RaceEnv` and :class:`admpcc.gym.RaceVectorEnv`
alike (the keyword arguments of ``gymnasium.make("admpcc/Race-v0", ...)`` are its fields).
:func:`parse_options` checks the ``options`` of a ``reset``. Every bad value raises a
``ValueError`` or ``TypeError`` that names the field or option.
"""

from __future__ import annotations

import math
import numbers
import os
from dataclasses import dataclass, fields

from .._sim import SurfaceMap, Track
from ..scenarios import Scenario, load_scenario
from ..tracks import resolve_track

__all__ = ["OPTION_KEYS", "RaceSettings", "build_settings", "parse_options"]

OPTION_KEYS = ("track", "surface", "theta0", "vx0")
"""The keys ``reset(options=...)`` accepts."""


@dataclass(frozen=True)
class RaceSettings:
    """One racing task: the circuit, its surface, the start, the episode's end and its reward.

    The race itself is a scenario's (:mod:`admpcc.scenarios`): ``track``, ``scale``,
    ``half_width``, ``surface``, ``vx0``, ``laps`` and ``dt`` left at None are taken from it.

    * ``scenario`` (default ``"quick"``: one lap of the project's own 915 m ``kart`` circuit at mu
      1.2 from 8 m/s): a built-in scenario's name, a TOML path, or an :class:`admpcc.Scenario`.
    * ``track``: a name resolved by :func:`admpcc.resolve_track`, a CSV path, or an
      :class:`admpcc.Track`.
    * ``scale``: multiplies positions and widths of a track given by name or path.
    * ``half_width`` (None: the scenario's on its own track, else the CSV's widths): the car
      crashes when its lateral offset from the centre line exceeds this many metres.
    * ``surface``: the peak friction everywhere, or an :class:`admpcc.SurfaceMap` with slippery
      zones (None: the scenario's ``mu``, and its zones on its own track).
    * ``theta0`` (default 0.0 m) and ``vx0``: the start, on the centre line at progress ``theta0``
      and heading along it.
    * ``laps``: the episode terminates when the car has driven this many laps.
    * ``time_limit`` (default 120.0 s of simulated time): the episode is truncated after it.
    * ``crash_penalty`` (default 100.0, in metres of progress): subtracted from the reward of
      the step in which the car leaves the track; the reward is otherwise the progress along the
      centre line in that step (m).
    * ``preview`` (default ``(0, 5, 10, 20, 40)`` m): distances ahead of the car along the centre
      line at which the observation holds its curvature.
    * ``random_start`` (default False): every reset whose options give no ``theta0`` draws it
      uniformly on the lap, and one without ``vx0`` draws it uniformly from ``vx0_range``.
    * ``vx0_range`` (default ``(5.0, 12.0)`` m/s): the range of a random start speed.
    * ``random_zones`` (default 0: off): every reset whose options give no ``surface`` replaces
      the zones of the surface by up to this many random slippery zones (their number uniform
      in ``0 .. random_zones``, placed by :func:`admpcc.layouts.zone_layout`).
    * ``zone_length`` (default ``(20.0, 100.0)`` m) and ``zone_mu`` (default ``(0.5, 1.1)``):
      the uniform ranges of a random zone's length and peak friction.
    * ``dt``: the control period, one env step.
    * ``substeps`` (default 10): RK4 sub-steps of the plant per period (SPEC §1: 10 x 5 ms).
    * ``render_size`` (default ``(640, 480)``): width and height in pixels of a rendered frame.
    """

    scenario: str | os.PathLike | Scenario = "quick"
    track: str | os.PathLike | Track | None = None
    scale: float | None = None
    half_width: float | None = None
    surface: float | SurfaceMap | None = None
    theta0: float = 0.0
    vx0: float | None = None
    laps: int | None = None
    time_limit: float = 120.0
    crash_penalty: float = 100.0
    preview: tuple[float, ...] = (0.0, 5.0, 10.0, 20.0, 40.0)
    random_start: bool = False
    vx0_range: tuple[float, float] = (5.0, 12.0)
    random_zones: int = 0
    zone_length: tuple[float, float] = (20.0, 100.0)
    zone_mu: tuple[float, float] = (0.5, 1.1)
    dt: float | None = None
    substeps: int = 10
    render_size: tuple[int, int] = (640, 480)

    def __post_init__(self) -> None:
        self._from_scenario()
        check_track(self.track, "RaceSettings.track")
        check_surface(self.surface, "RaceSettings.surface")
        _positive("scale", self.scale)
        if self.half_width is not None:
            _positive("half_width", self.half_width)
        _number("theta0", self.theta0)
        _number("vx0", self.vx0, lo=0.0)
        _count("laps", self.laps, 1)
        _positive("time_limit", self.time_limit)
        _number("crash_penalty", self.crash_penalty, lo=0.0)
        object.__setattr__(self, "preview", _distances(self.preview))
        if not isinstance(self.random_start, bool):
            raise TypeError(f"RaceSettings.random_start must be True or False, got {self.random_start!r}")
        object.__setattr__(self, "vx0_range", _range("vx0_range", self.vx0_range, 0.0))
        _count("random_zones", self.random_zones, 0)
        object.__setattr__(self, "zone_length", _range("zone_length", self.zone_length, 0.0, open_lo=True))
        object.__setattr__(self, "zone_mu", _range("zone_mu", self.zone_mu, 0.0, 2.0, open_lo=True))
        _positive("dt", self.dt)
        _count("substeps", self.substeps, 1)
        size = tuple(self.render_size) if isinstance(self.render_size, (tuple, list)) else ()
        if len(size) != 2:
            raise TypeError(f"RaceSettings.render_size must be (width, height) in pixels, got {self.render_size!r}")
        for name, value in zip(("width", "height"), size):
            _count(f"render_size {name}", value, 16)
        object.__setattr__(self, "render_size", size)

    def _from_scenario(self) -> None:
        """The scenario's values of the race fields left at None."""
        scenario = self.scenario
        if not isinstance(scenario, Scenario):
            if not isinstance(scenario, (str, os.PathLike)):
                raise TypeError(f"RaceSettings.scenario must be a scenario name, a TOML path or an admpcc.Scenario, "
                                f"got {type(scenario).__name__}")
            scenario = load_scenario(scenario)
            object.__setattr__(self, "scenario", scenario)
        given = {"track": self.track, "scale": self.scale, "vx0": self.vx0, "laps": self.laps, "dt": self.dt}
        for name, value in given.items():
            if value is None:
                object.__setattr__(self, name, getattr(scenario, name))
        own_track = self.track == scenario.track and self.scale == scenario.scale
        if self.half_width is None and own_track:
            object.__setattr__(self, "half_width", scenario.half_width)
        if self.surface is None:
            surface = scenario.mu
            if scenario.zones and own_track:  # metres of the scenario's lap, known once its track is
                length = Track.from_csv(str(resolve_track(scenario.track)), scale=scenario.scale).length
                surface = SurfaceMap(scenario.mu, list(scenario.zones_m(length)))
            object.__setattr__(self, "surface", surface)

    @property
    def max_steps(self) -> int:
        """Env steps in ``time_limit``."""
        return max(1, math.ceil(self.time_limit / self.dt - 1e-9))


def build_settings(settings: RaceSettings | None, overrides: dict) -> RaceSettings:
    """``settings`` (default: :class:`RaceSettings`) with the fields in ``overrides`` replaced;
    an unknown name is a ``TypeError`` listing the known ones."""
    known = {f.name for f in fields(RaceSettings)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise TypeError(f"unknown setting(s) {', '.join(map(repr, unknown))}; known: {', '.join(sorted(known))}")
    if settings is not None and not isinstance(settings, RaceSettings):
        raise TypeError(f"settings must be a RaceSettings, got {type(settings).__name__}")
    base = settings or RaceSettings()
    if not overrides:
        return base
    values = {f.name: getattr(base, f.name) for f in fields(RaceSettings)}
    return RaceSettings(**{**values, **overrides})


def parse_options(options: dict | None, n: int | None = None) -> dict:
    """The checked ``options`` of a reset: ``track`` and ``surface`` as given (checked), ``theta0``
    and ``vx0`` as floats, or with ``n`` (the vector env) as one float or a list of ``n``."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise TypeError(f"reset options must be a dict, got {type(options).__name__}")
    unknown = sorted(set(options) - set(OPTION_KEYS))
    if unknown:
        raise ValueError(f"unknown reset option(s) {', '.join(map(repr, unknown))}; known: {', '.join(OPTION_KEYS)}")
    out = dict(options)
    if "track" in out:
        check_track(out["track"], "reset option 'track'")
    if "surface" in out:
        check_surface(out["surface"], "reset option 'surface'")
    for key, lo in (("theta0", None), ("vx0", 0.0)):
        if key in out:
            out[key] = _per_car(key, out[key], lo, n)
    return out


def check_track(track, where: str) -> None:
    """A track spec is a name, a path or a Track."""
    if not isinstance(track, (str, os.PathLike, Track)):
        raise TypeError(f"{where} must be a track name, a CSV path or an admpcc.Track, got {type(track).__name__}")


def check_surface(surface, where: str) -> None:
    """A surface spec is a SurfaceMap or a friction in (0, 2]."""
    if isinstance(surface, SurfaceMap):
        return
    if isinstance(surface, bool) or not isinstance(surface, numbers.Real):
        raise TypeError(f"{where} must be a peak friction mu or an admpcc.SurfaceMap, got {type(surface).__name__}")
    if not 0.0 < surface <= 2.0:
        kind = "negative" if surface < 0 else "out of range"
        raise ValueError(f"{where}: friction mu must be in (0, 2], got {surface} ({kind})")


def _per_car(key, value, lo, n):
    if n is not None and not isinstance(value, numbers.Real):
        try:
            values = [float(v) for v in value]
        except (TypeError, ValueError):
            raise TypeError(f"reset option {key!r} must be a number or {n} numbers, got {value!r}") from None
        if len(values) != n:
            raise ValueError(f"reset option {key!r} must be a number or {n} numbers, got {len(values)}")
        for v in values:
            _number(key, v, lo, where="reset option")
        return values
    _number(key, value, lo, where="reset option")
    return float(value)


def _number(name, value, lo=None, *, where="RaceSettings."):
    label = f"{where}{name}" if where.endswith(".") else f"{where} {name!r}"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{label} must be a number, got {type(value).__name__}")
    if not math.isfinite(value):
        raise ValueError(f"{label} must be finite, got {value}")
    if lo is not None and value < lo:
        raise ValueError(f"{label} must be >= {lo}, got {value}")


def _positive(name, value):
    _number(name, value)
    if value <= 0:
        raise ValueError(f"RaceSettings.{name} must be > 0, got {value}")


def _count(name, value, lo):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"RaceSettings.{name} must be an integer, got {value!r}")
    if value < lo:
        raise ValueError(f"RaceSettings.{name} must be >= {lo}, got {value}")


def _distances(values) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise TypeError(f"RaceSettings.preview must be distances in metres, got {values!r}") from None
    if not out or not all(math.isfinite(v) and v >= 0 for v in out):
        raise ValueError(f"RaceSettings.preview must be one or more finite distances >= 0 m, got {values!r}")
    return out


def _range(name, value, lo, hi=math.inf, open_lo=False) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise TypeError(f"RaceSettings.{name} must be a pair (low, high), got {value!r}") from None
    low_ok = a > lo if open_lo else a >= lo
    if not (low_ok and a <= b <= hi and math.isfinite(b)):
        bound = f"{'(' if open_lo else '['}{lo}, {hi}]"
        raise ValueError(f"RaceSettings.{name} must be low <= high within {bound}, got {value!r}")
    return a, b
