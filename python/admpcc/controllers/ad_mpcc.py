"""AD-MPCC: the MPCC with the MHE's ``eta`` and the weights PaIML predicts from that ``eta``."""

from __future__ import annotations

import time

from ..defaults import GRIP, MHE_SINGLE
from .ampcc import Road
from .base import Action, MPCCLoop, Observation


class ADMPCCController(MPCCLoop):
    """AD-MPCC (paper §III): the MHE's ``eta`` (as :class:`AMPCCController`, with its ``grip``
    and MHE settings) and ``q`` from PaIML at the current state under the ``eta`` believed at the
    car (the authors' code used the nominal ``eta`` here). ``model`` and ``q_period`` as for
    :class:`DiffMPCCController`."""

    name = "ad-mpcc"

    def __init__(self, track, *, model=None, q_period: int = 1, mhe_T: int = MHE_SINGLE["T"],
                 mhe_c: float = MHE_SINGLE["c"], mhe_sigma: float = MHE_SINGLE["sigma"],
                 mhe_prior: str = "paper", grip: str = GRIP, grip_settings=None, **settings):
        from ..paiml import PaIMLModel, WeightPredictor

        super().__init__(track, **settings)
        self.road = Road(self, mhe_T, mhe_c, mhe_sigma, mhe_prior, grip, grip_settings)
        self.mhe = self.road.mhe
        self.weights = WeightPredictor(PaIMLModel.load(model), q_period, self.params, self.mpcc.ref)

    @property
    def grip_map(self):
        """The friction map (``grip == "map"``), else None."""
        return self.road.grip_map

    def reset(self, obs: Observation) -> None:
        self.road.reset()
        self.weights.reset()
        super().reset(obs)

    def act(self, obs: Observation) -> Action:
        t0 = time.perf_counter()
        here, plan = self.road.update(obs)
        t1 = time.perf_counter()
        before = self.weights.clamped
        q = self.weights(obs.state, obs.theta, here)
        t2 = time.perf_counter()
        return self.solve(obs, plan, q, t0, {"mhe": 1e3 * (t1 - t0), "paiml": 1e3 * (t2 - t1)},
                          {"paiml_clamped": self.weights.clamped - before}, eta_here=here)
