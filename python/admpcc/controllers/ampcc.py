"""A-MPCC: the MPCC with the road estimated by the MHE, fixed weights ``q``; and what both
adaptive controllers share (:class:`Road`, :class:`AdaptiveLoop`)."""

from __future__ import annotations

import time

import numpy as np

from ..defaults import ETA_GT, GRIP, GRIPS, MHE_SINGLE
from .base import Action, MPCCLoop, Observation


class Road:
    """The adaptive controllers' view of the road: the MHE (paper eq. 4, prior ``eta_gt`` or the
    centre ``mhe_prior`` names, :mod:`admpcc.estimation`) and, with ``grip == "map"``, a
    :class:`admpcc.grip.GripBelief` fed from it. ``update`` returns the ``eta`` at the car (for
    the logs and PaIML's features) and what the MPCC plans with (that ``eta``, or a function of
    ``theta`` from the map)."""

    def __init__(self, loop: MPCCLoop, mhe_T: int, mhe_c: float, mhe_sigma: float, mhe_prior: str,
                 grip: str, grip_settings=None):
        from ..estimation import MHE
        from ..grip import GripBelief, GripSettings

        if grip not in GRIPS:
            raise ValueError(f"unknown grip {grip!r}; choose one of {', '.join(GRIPS)}")
        if mhe_prior == "map" and grip != "map":
            raise ValueError("mhe_prior 'map' needs grip 'map'")
        self.mhe = MHE(T=mhe_T, c=mhe_c, sigma=mhe_sigma, eta_gt=ETA_GT, params=loop.params,
                       dt=loop.mpcc.config.dt, prior=mhe_prior)
        self.belief = (GripBelief(loop.mpcc.ref.length, loop.params, grip_settings or GripSettings())
                       if grip == "map" else None)

    def reset(self) -> None:
        """A new run: the MHE forgets its window; the map is kept (what the road was like is
        still worth knowing)."""
        self.mhe.reset()

    def update(self, obs: Observation):
        """``(eta at the car, what the MPCC plans with)`` after the MHE's update at ``obs``."""
        eta = self.mhe.update(obs.state, obs.u_prev)
        if self.belief is None:
            return eta, eta
        self.belief.observe(obs.time, obs.state, obs.theta, eta)
        plan = self.belief.stages(eta)
        here = plan(np.array([obs.theta]))[0] if callable(plan) else eta
        if self.mhe.prior == "map":
            mean = self.belief.map.mean[self.belief.map.cell(obs.theta)]
            if np.isfinite(mean):
                self.mhe.recentre(self.belief.scaled(eta, mean))
        return here, plan


class AdaptiveLoop(MPCCLoop):
    """The MPCC loop with a :class:`Road`: what A-MPCC and AD-MPCC share. ``mhe_T``, ``mhe_c``,
    ``mhe_sigma``, ``mhe_prior``: the MHE's window, forgetting factor, prior weight (SPEC §4) and
    prior centre (:data:`admpcc.defaults.MHE_PRIORS`); ``grip``, ``grip_settings``: see
    :data:`admpcc.defaults.GRIPS` and :class:`admpcc.grip.GripSettings`; the other settings are
    :class:`MPCCLoop`'s."""

    def __init__(self, track, *, mhe_T: int = MHE_SINGLE["T"], mhe_c: float = MHE_SINGLE["c"],
                 mhe_sigma: float = MHE_SINGLE["sigma"], mhe_prior: str = "paper", grip: str = GRIP,
                 grip_settings=None, **settings):
        super().__init__(track, **settings)
        self.road = Road(self, mhe_T, mhe_c, mhe_sigma, mhe_prior, grip, grip_settings)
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
    ``grip == "map"``), fixed ``q``; settings as :class:`AdaptiveLoop`'s.

    The MHE is fed each measured state with the input the plant applied since the previous one
    (``Observation.u_prev``), then the MPCC solves with the fresh estimate.
    """

    name = "a-mpcc"

    def act(self, obs: Observation) -> Action:
        t0 = time.perf_counter()
        here, plan = self.road.update(obs)
        return self.solve(obs, plan, self.q, t0, {"mhe": 1e3 * (time.perf_counter() - t0)}, eta_here=here)
