"""The paper's baseline controller: the MPCC with a fixed ``eta`` and fixed weights ``q``."""

from __future__ import annotations

import time

import numpy as np

from ..defaults import ETA_GT
from .base import Action, MPCCLoop, Observation


class MPCCController(MPCCLoop):
    """MPCC with a fixed ``eta`` (default ``eta_gt``) and fixed ``q``; the other settings are
    :class:`MPCCLoop`'s."""

    name = "mpcc"

    def __init__(self, track, *, eta=None, **settings):
        super().__init__(track, **settings)
        self.eta = np.asarray(ETA_GT if eta is None else eta, dtype=float)

    def act(self, obs: Observation) -> Action:
        return self.solve(obs, self.eta, self.q, time.perf_counter(), {})
