"""The paper's baseline controller: the MPCC with a fixed ``eta`` and fixed weights ``q``."""

from __future__ import annotations

import time

import numpy as np

from ..defaults import ETA_GT
from ..model import eta_from_mu
from .base import Action, MPCCLoop, Observation


def fixed_eta(settings) -> np.ndarray:
    """The ``eta`` the fixed-``eta`` controllers plan with: ``eta(settings.mu)``, or ``eta_gt``."""
    return np.asarray(ETA_GT if settings.mu is None else eta_from_mu(settings.mu), dtype=float)


class MPCCController(MPCCLoop):
    """MPCC with a fixed ``eta`` (:func:`fixed_eta`) and fixed ``q`` (``settings.mpcc.q``); the
    arguments are :class:`MPCCLoop`'s."""

    name = "mpcc"

    def __init__(self, track, settings=None, params=None, *, half_width=None):
        super().__init__(track, settings, params, half_width=half_width)
        self.eta = fixed_eta(self.settings)

    def act(self, obs: Observation) -> Action:
        return self.solve(obs, self.eta, self.q, time.perf_counter(), {})
