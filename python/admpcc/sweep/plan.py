"""The races of a sweep: one scenario and controller on each of several tracks, per solver.

Tracks are named as everywhere (:func:`admpcc.tracks.resolve_track`: a name on the search path or
a CSV path); ``all`` is every track :func:`admpcc.tracks.list_tracks` finds. Every name is
resolved when the plan is made, so a typo fails before any race runs.
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .._sim import Track
from ..controllers.registry import CONTROLLERS
from ..defaults import GRIPS, SOLVERS
from ..layouts import zone_layout
from ..scenarios import BUILTIN_SCENARIOS, load_scenario
from ..tracks import list_tracks, resolve_track

ALL = "all"
"""The ``--tracks`` value that means every track on the search path."""


@dataclass(frozen=True)
class SweepSpec:
    """One race of the sweep, everything that decides its outcome.

    ``key`` names its folder ``OUT/runs/KEY``; ``track`` is the name as given (or a CSV path) and
    ``track_path`` the file it resolved to; ``scenario`` a built-in name or an absolute TOML path;
    ``scale`` and ``laps`` replace the scenario's where not None; ``model`` is the PaIML model
    folder of the learned controllers (None: the scenario's, else the track's shipped one); ``log``
    writes ``run.mcap`` (the montage is drawn from it); ``zones`` ((start_m, end_m, mu)) replace
    the scenario's surface zones where not None; ``grip`` the adaptive controllers' friction
    map setting where not None (:data:`admpcc.defaults.GRIPS`); ``realtime`` runs the plant against
    the wall clock (:func:`admpcc.race.run_race`), one control period per ``dt``.
    """

    key: str
    track: str
    track_path: str
    controller: str
    scenario: str
    solver: str
    scale: float | None = None
    laps: int | None = None
    model: str | None = None
    log: bool = True
    zones: tuple | None = None
    grip: str | None = None
    realtime: bool = False

    def to_dict(self) -> dict:
        return asdict(self)


def _names(tracks) -> list[str]:
    """``tracks`` as a list of names: a comma-separated string or an iterable of such strings."""
    if isinstance(tracks, str):
        tracks = [tracks]
    names = [n.strip() for part in tracks for n in str(part).split(",") if n.strip()]
    if not names:
        raise ValueError("--tracks: name at least one track, or 'all'")
    return names


def resolve_tracks(tracks) -> list[tuple[str, Path]]:
    """``[(name, csv_path)]`` of ``tracks`` (names, paths, or ``all``), in the order given (``all``:
    :func:`~admpcc.tracks.list_tracks`'s), each once; raises
    :class:`~admpcc.tracks.TrackNotFoundError` for a name that does not resolve."""

    out: dict[str, Path] = {}
    for name in _names(tracks):
        if name == ALL:
            for entry in list_tracks():
                out.setdefault(entry.name, entry.path)
        else:
            out.setdefault(name, resolve_track(name))
    return list(out.items())


def _key_part(text: str) -> str:
    """A folder-name-safe form of a track name or path."""
    stem = Path(text).stem if ("/" in text or text.endswith(".csv")) else text
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", stem) or "track"


def plan_sweep(tracks, controller: str, scenario: str, solvers=(None,), scale: float | None = None,
               laps: int | None = None, model: str | None = None, log: bool = True,
               zones_seed: int | None = None, grip: str | None = None,
               realtime: bool = False) -> list[SweepSpec]:
    """The races of a sweep: every track of ``tracks`` (:func:`resolve_tracks`) with each of
    ``solvers`` (``None``: the scenario's own). With ``zones_seed`` the k-th track's surface is
    the seeded layout of :func:`admpcc.layouts.zone_layout` (``default_rng(zones_seed +
    k)``, on its lap at the sweep's scale) instead of the scenario's zones. Raises ValueError for
    a bad scale, lap count, zones seed, solver, controller or grip, and for two tracks whose keys would
    collide."""

    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}; choose one of {', '.join(CONTROLLERS)}")
    if scale is not None and not scale > 0:
        raise ValueError(f"--scale must be > 0, got {scale}")
    if laps is not None and laps < 1:
        raise ValueError(f"--laps must be >= 1, got {laps}")
    if zones_seed is not None and zones_seed < 0:  # NumPy's generators take no negative seed
        raise ValueError(f"--zones-seed must be >= 0, got {zones_seed}")
    base = load_scenario(scenario)
    if scenario not in BUILTIN_SCENARIOS:  # a file: found the same from any worker's folder
        scenario = str(Path(scenario).expanduser().resolve())
    if grip is not None and grip not in GRIPS:
        raise ValueError(f"unknown grip {grip!r}; choose one of {', '.join(GRIPS)}")
    solvers = [s or base.controller.mpcc.solver for s in solvers]
    for s in solvers:
        if s not in SOLVERS:
            raise ValueError(f"unknown solver {s!r}; choose one of {', '.join(SOLVERS)}")
    plan, seen = [], {}
    for k, (name, path) in enumerate(resolve_tracks(tracks)):
        part = _key_part(name)
        if part in seen:
            raise ValueError(f"tracks {seen[part]!r} and {name!r} would share the folder name {part!r}")
        seen[part] = name
        zones = None if zones_seed is None else _layout(path, base.scale if scale is None else scale, zones_seed + k)
        for solver in dict.fromkeys(solvers):
            plan.append(SweepSpec(f"{part}-{solver}", name, str(path), controller, scenario, solver,
                                  scale, laps, model, log, zones, grip, realtime))
    return plan


def _layout(path: Path, scale: float, seed: int) -> tuple:
    """The seeded zone layout (lists, as JSON keeps them) on the lap of ``path`` at ``scale``."""


    length = Track.from_csv(str(path), scale=scale).length
    try:
        return tuple(list(z) for z in zone_layout(length, np.random.default_rng(seed)))
    except ValueError as e:
        raise ValueError(f"{path.stem}: {e}; --zones-seed needs longer laps") from None
