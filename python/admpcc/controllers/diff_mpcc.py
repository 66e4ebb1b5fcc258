"""Diff-MPCC: the MPCC with the nominal ``eta_gt`` and the weights ``q`` PaIML predicts from it."""

from __future__ import annotations

import time

import numpy as np

from ..defaults import ETA_GT
from .base import Action, MPCCLoop, Observation


class DiffMPCCController(MPCCLoop):
    """Diff-MPCC (paper §III): ``eta_gt``, and ``q`` from PaIML at the current state under
    ``eta_gt``. ``model``: a model folder (default: the track's, :func:`admpcc.paiml.model_for_track`);
    ``q_period``: control steps between two predictions of ``q`` (default 1: every step); the
    other settings are :class:`MPCCLoop`'s."""

    name = "diff-mpcc"

    def __init__(self, track, *, model=None, q_period: int = 1, eta=None, **settings):
        from ..paiml import WeightPredictor

        super().__init__(track, **settings)
        self.eta = np.asarray(ETA_GT if eta is None else eta, dtype=float)
        self.weights = WeightPredictor(model, q_period, self.params, self.mpcc.ref)

    def reset(self, obs: Observation) -> None:
        self.weights.reset()
        super().reset(obs)

    def act(self, obs: Observation) -> Action:
        t0 = time.perf_counter()
        before = self.weights.clamped
        q = self.weights(obs.state, obs.theta, self.eta)
        return self.solve(obs, self.eta, q, t0, {"paiml": 1e3 * (time.perf_counter() - t0)},
                          {"paiml_clamped": self.weights.clamped - before})
