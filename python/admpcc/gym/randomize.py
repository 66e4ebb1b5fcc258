"""The start and surface of one episode: from the reset options, else the settings, else drawn.

Both environments call :func:`episode_start` once per car and reset, with that car's
``numpy.random.Generator``, so a car of :class:`admpcc.gym.RaceVectorEnv` seeded with ``s``
draws exactly what a :class:`admpcc.gym.RaceEnv` reset with ``seed=s`` draws.
"""

from __future__ import annotations

import numpy as np

from .._sim import SurfaceMap
from ..layouts import zone_layout
from .settings import RaceSettings

__all__ = ["draw_zones", "episode_start"]


def episode_start(rng: np.random.Generator | None, settings: RaceSettings, length: float, base: SurfaceMap,
                  theta0: float | None = None, vx0: float | None = None,
                  surface_given: bool = False) -> tuple[float, float, SurfaceMap]:
    """``(theta0 in [0, length), vx0, surface)`` of an episode on a lap of ``length`` m.

    ``theta0`` and ``vx0`` are the reset options' (None: not given); without them the start is
    drawn (``settings.random_start``) or the settings'. ``base`` is the surface in force; unless
    the options gave it (``surface_given``), ``settings.random_zones`` replaces its zones. Draws
    happen in a fixed order (``theta0``, ``vx0``, the zones), only for what is drawn; ``rng``
    may be None when nothing is.
    """
    if theta0 is None:
        theta0 = rng.uniform(0.0, length) if settings.random_start else settings.theta0
    if vx0 is None:
        vx0 = rng.uniform(*settings.vx0_range) if settings.random_start else settings.vx0
    surface = base
    if settings.random_zones and not surface_given:
        surface = draw_zones(rng, settings, length, base.default_mu)
    return float(np.mod(theta0, length)), float(vx0), surface


def draw_zones(rng: np.random.Generator, settings: RaceSettings, length: float, default_mu: float) -> SurfaceMap:
    """Between 0 and ``settings.random_zones`` slippery zones (their number uniform) on a
    surface of ``default_mu``: :func:`admpcc.layouts.zone_layout` with lengths uniform in
    ``zone_length`` and peak frictions uniform in ``zone_mu``, apart and inside the lap."""
    zones = zone_layout(length, rng, (0, settings.random_zones), settings.zone_length, settings.zone_mu,
                        gap_m=0.0, rounded=False)
    return SurfaceMap(default_mu, list(zones))
