"""A-MPCC: the MPCC with the road estimated by the MHE, fixed weights ``q``; and what both
adaptive controllers share (:class:`Road`, :class:`AdaptiveLoop`)."""

from __future__ import annotations

import time

import numpy as np

from ..defaults import ETA_GT
from ..estimation.mhe import MHE
from ..grip.belief import GripBelief
from .base import Action, MPCCLoop, Observation


class Road:
    """The adaptive controllers' view of the road: the MHE (paper eq. 4, ``settings.mhe``,
    :mod:`admpcc.estimation`) and, with ``settings.grip.mode == "map"``, a
    :class:`admpcc.grip.GripBelief` fed from it. ``update`` returns the ``eta`` at the car (for
    the logs and PaIML's features) and what the MPCC plans with (that ``eta``, or a function of
    ``theta`` from the map)."""

    def __init__(self, loop: MPCCLoop):
        s, config = loop.settings, loop.mpcc.config
        self.mhe = MHE(s.mhe, eta_gt=ETA_GT, params=loop.params, dt=config.dt, substeps=config.M)
        self.belief = (GripBelief(loop.mpcc.ref.length, loop.params, s.grip, config.profile_factor)
                       if s.grip.mode == "map" else None)
        self.dt = config.dt

    def reset(self) -> None:
        """A new run: the MHE forgets its window; the map is kept (what the road was like is
        still worth knowing)."""
        self.mhe.reset()

    def update(self, obs: Observation):
        """``(eta at the car, what the MPCC plans with)`` after the MHE's update at ``obs``."""
        eta = self.mhe.update(obs.state, obs.u_prev)
        if self.belief is None:
            return eta, eta
        self.belief.observe(obs.time, obs.state, obs.theta, eta, dt=self.dt)
        plan = self.belief.stages(eta)
        here = plan(np.array([obs.theta]))[0] if callable(plan) else eta
        if self.mhe.prior == "map":
            mean = self.belief.map.mean[self.belief.map.cell(obs.theta)]
            if np.isfinite(mean):
                self.mhe.recentre(self.belief.scaled(eta, mean))
        return here, plan


class AdaptiveLoop(MPCCLoop):
    """The MPCC loop with a :class:`Road`: what A-MPCC and AD-MPCC share; the MHE is configured
    by ``settings.mhe`` and the friction map by ``settings.grip``, the rest as :class:`MPCCLoop`."""

    def __init__(self, track, settings=None, params=None, *, half_width=None):
        super().__init__(track, settings, params, half_width=half_width)
        self.road = Road(self)
        self.mhe = self.road.mhe

    @property
    def grip_map(self):
        """The friction map (``grip == "map"``), else None."""
        return None if self.road.belief is None else self.road.belief.map

    def reset(self, obs: Observation) -> None:
        self.road.reset()
        super().reset(obs)


class AMPCCController(AdaptiveLoop):
    """A-MPCC: the MPCC solved with the MHE's ``eta`` (lowered ahead by the friction map with
    ``settings.grip.mode == "map"``), fixed ``q``; settings as :class:`AdaptiveLoop`'s.

    The MHE is fed each measured state with the input the plant applied since the previous one
    (``Observation.u_prev``), then the MPCC solves with the fresh estimate.
    """

    name = "a-mpcc"

    def act(self, obs: Observation) -> Action:
        t0 = time.perf_counter()
        here, plan = self.road.update(obs)
        return self.solve(obs, plan, self.q, t0, {"mhe": 1e3 * (time.perf_counter() - t0)}, eta_here=here)
