"""Diff-MPCC: the MPCC with the nominal ``eta_gt`` and the weights ``q`` PaIML predicts from it."""

from __future__ import annotations

import time

from ..paiml.online import WeightPredictor
from .base import Action, MPCCLoop, Observation
from .mpcc import fixed_eta


class DiffMPCCController(MPCCLoop):
    """Diff-MPCC (paper §III): a fixed ``eta`` (``eta_gt``, or :func:`~.mpcc.fixed_eta` of the
    settings), and ``q`` from PaIML at the current state under it (``settings.paiml``: the model
    and how often it predicts); the arguments are :class:`MPCCLoop`'s."""

    name = "diff-mpcc"

    def __init__(self, track, settings=None, params=None, *, half_width=None):
        super().__init__(track, settings, params, half_width=half_width)
        self.eta = fixed_eta(self.settings)
        self.weights = WeightPredictor.from_settings(self.settings.paiml, self.params, self.mpcc.ref, self.mpcc)

    def reset(self, obs: Observation) -> None:
        self.weights.reset()
        super().reset(obs)

    def act(self, obs: Observation) -> Action:
        t0 = time.perf_counter()
        before = self.weights.clamped
        q = self.weights(obs.state, obs.theta, self.eta)
        return self.solve(obs, self.eta, q, t0, {"paiml": 1e3 * (time.perf_counter() - t0)},
                          {"paiml_clamped": self.weights.clamped - before})
