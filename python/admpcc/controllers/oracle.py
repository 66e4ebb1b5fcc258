"""The oracle reference: the MPCC told the true surface.

Each stage of the horizon and each point of the viability envelope is planned with ``eta(mu)``
of the scenario's surface map where that stage is (its zones, :class:`admpcc.SurfaceMap`): the
lap a controller with the same weights ``q`` (``mpcc``'s, ``Q0`` by default) could drive knowing
the grip before its tyres touch it. It is no controller a car could run; it is the reference
that adaptive controllers with those weights are measured against (learned weights need an
oracle with weights as fast: ``[controller] tuned``).
"""

from __future__ import annotations

import time

import numpy as np

from ..model import eta_from_mu
from .base import Action, MPCCLoop, Observation


class SurfaceEta:
    """``eta(mu)`` of a surface map, as a function of centre-line positions ``theta`` (what
    :meth:`admpcc.mpcc.MPCC.solve` takes): ``default_mu`` everywhere but on the
    ``[start, end)`` metres of each of ``zones`` ((start_m, end_m, mu), repeated every lap)."""

    def __init__(self, default_mu: float, zones):
        self.default_mu = float(default_mu)
        self.zones = [tuple(map(float, z)) for z in zones]
        self._eta = {mu: np.asarray(eta_from_mu(mu), dtype=float)
                     for mu in {self.default_mu, *(z[2] for z in self.zones)}}
        self.envelope_key = ("surface", self.default_mu, tuple(self.zones))  # the map never changes

    def mu(self, theta) -> np.ndarray:
        theta = np.atleast_1d(np.asarray(theta, dtype=float))
        mu = np.full(theta.shape, self.default_mu)
        for start, end, zone_mu in self.zones:
            mu[(theta >= start) & (theta < end)] = zone_mu
        return mu

    def __call__(self, theta) -> np.ndarray:
        mu = self.mu(theta)
        return np.stack([self._eta[m] for m in mu])


class OracleController(MPCCLoop):
    """The MPCC with the true surface's ``eta`` per stage and fixed ``q`` (``settings.mpcc.q``);
    ``surface``: the scenario's ``(default_mu, zones)`` with zones as ``(start_m, end_m, mu)``
    (:meth:`admpcc.scenarios.Scenario.zones_m`), ``changes`` the surfaces of later laps as
    ``{lap: (default_mu, zones)}`` (:meth:`~admpcc.scenarios.Scenario.surface_on_lap`); the
    other arguments are :class:`MPCCLoop`'s. Its horizon sees one lap's surface, the lap the car
    is on."""

    name = "oracle"

    def __init__(self, track, settings=None, params=None, *, half_width=None, surface=(1.2, ()), changes=None):
        super().__init__(track, settings, params, half_width=half_width)
        self.surface = SurfaceEta(*surface)
        self._laps = sorted((lap, SurfaceEta(*s)) for lap, s in (changes or {}).items())

    @classmethod
    def from_scenario(cls, track, scenario, params=None):
        changes = {c.lap: scenario.surface_on_lap(c.lap, track.length) for c in scenario.surface_changes}
        return cls(track, scenario.controller, params, half_width=scenario.half_width,
                   surface=(scenario.mu, scenario.zones_m(track.length)), changes=changes)

    def surface_on_lap(self, lap: int) -> SurfaceEta:
        """The surface of lap ``lap`` (1 is the first)."""
        return next((s for first, s in reversed(self._laps) if first <= lap), self.surface)

    def act(self, obs: Observation) -> Action:
        surface = self.surface_on_lap(obs.laps + 1)
        return self.solve(obs, surface, self.q, time.perf_counter(), {}, eta_here=surface(obs.theta)[0])
