"""AD-MPCC: the MPCC with the MHE's ``eta`` and the weights PaIML predicts from that ``eta``."""

from __future__ import annotations

import time

from ..paiml.online import WeightPredictor
from .ampcc import AdaptiveLoop
from .base import Action, Observation


class ADMPCCController(AdaptiveLoop):
    """AD-MPCC (paper §III): the MHE's ``eta`` (as :class:`AMPCCController`, with its grip and
    MHE settings, :class:`AdaptiveLoop`) and ``q`` from PaIML (``settings.paiml``) at the current
    state under the ``eta`` believed at the car (the authors' code used the nominal ``eta``
    here); the arguments are :class:`MPCCLoop`'s."""

    name = "ad-mpcc"

    def __init__(self, track, settings=None, params=None, *, half_width=None):
        super().__init__(track, settings, params, half_width=half_width)
        self.weights = WeightPredictor.from_settings(self.settings.paiml, self.params, self.mpcc.ref, self.mpcc)

    def reset(self, obs: Observation) -> None:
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
