"""AD-MPCC: the MPCC with the MHE's ``eta`` and the weights PaIML predicts from that ``eta``."""

from __future__ import annotations

import time

from ..defaults import MHE_SINGLE
from .ampcc import make_mhe
from .base import Action, MPCCLoop, Observation


class ADMPCCController(MPCCLoop):
    """AD-MPCC (paper §III): the MHE's ``eta`` (as :class:`AMPCCController`) and ``q`` from
    PaIML at the current state under that ``eta`` (the authors' code used the nominal ``eta``
    here). ``model`` and ``q_period`` as for :class:`DiffMPCCController`, the MHE's settings as
    for :class:`AMPCCController`."""

    name = "ad-mpcc"

    def __init__(self, track, *, model=None, q_period: int = 1, mhe_T: int = MHE_SINGLE["T"],
                 mhe_c: float = MHE_SINGLE["c"], mhe_sigma: float = MHE_SINGLE["sigma"], **settings):
        from ..paiml import PaIMLModel, WeightPredictor

        super().__init__(track, **settings)
        self.mhe = make_mhe(self, mhe_T, mhe_c, mhe_sigma, self.mpcc.config.dt)
        self.weights = WeightPredictor(PaIMLModel.load(model), q_period, self.params)

    def reset(self, obs: Observation) -> None:
        self.mhe.reset()
        self.weights.reset()
        super().reset(obs)

    def act(self, obs: Observation) -> Action:
        t0 = time.perf_counter()
        eta = self.mhe.update(obs.state, obs.u_prev)
        t1 = time.perf_counter()
        before = self.weights.clamped
        q = self.weights(obs.state, obs.theta, eta)
        t2 = time.perf_counter()
        return self.solve(obs, eta, q, t0, {"mhe": 1e3 * (t1 - t0), "paiml": 1e3 * (t2 - t1)},
                          {"paiml_clamped": self.weights.clamped - before})
