"""What an adaptive controller plans with: the MHE's estimate, lowered ahead where the map is
cautious.

Each stage of the MPCC's horizon (and each point of the viability envelope) is planned with the
smaller of the MHE's current peak friction and the map's cautious value where that stage is
(:meth:`GripMap.cautious`), where the map's is lower by more than ``GripSettings.tolerance``.
The estimate is lowered by scaling both axles' ``D`` by the same factor and their ``B`` by its
inverse, which keeps the cornering stiffness ``B C D`` that the MHE's parametrisation ties
(:mod:`admpcc.estimation.mhe`).
"""

from __future__ import annotations

import numpy as np

from ..estimation.mhe import utilisation
from ..model import effective_peak_friction
from .map import GripMap, GripSettings
from .verified import produced_friction

_D, _B = [0, 3], [2, 5]


class GripBelief:
    """A :class:`GripMap` of a lap of ``length_m`` fed from an MHE's estimates (``observe`` each
    control period) and the per-position ``eta`` it implies (``stages``); ``params``: the
    vehicle's (axle loads of the effective friction and the utilisation)."""

    def __init__(self, length_m: float, params, settings: GripSettings = GripSettings()):
        self.map = GripMap(length_m, settings)
        self.params = params
        self._last = None  # (time, state, theta) of the last observation

    def reset(self) -> None:
        self.map.reset()
        self._last = None

    def observe(self, time: float, state, theta: float, eta, dt: float | None = None) -> bool:
        """Offer the map the MHE's estimate ``eta`` at the car's ``state`` and ``theta``; whether
        it was identified there (and so taken). With ``dt`` (the control period), the period
        since the last observation, if it was that long, verifies the grip where it began."""
        state = np.asarray(state, dtype=float)
        last, self._last = self._last, (float(time), state.copy(), float(theta))
        if dt is not None and last is not None and abs(time - last[0] - dt) < 1e-6:
            self.map.verify(last[0], last[2], produced_friction(last[1], state, dt, self.params))
        mu = effective_peak_friction(eta, self.params)[2]
        return self.map.update(time, theta, mu, utilisation(state, eta, self.params))

    def scaled(self, eta, mu: float) -> np.ndarray:
        """``eta`` with the effective peak friction ``mu`` (module docstring)."""
        eta = np.asarray(eta, dtype=float)
        return _scale(eta, np.array([[mu / effective_peak_friction(eta, self.params)[2]]]))[0]

    def stages(self, eta):
        """``eta`` where the map says nothing lower, else a function of ``theta`` giving each
        position's ``eta`` (``(n, 7)``) lowered to the map's cautious value there: what
        :meth:`admpcc.mpcc.MPCC.solve` takes."""
        eta = np.asarray(eta, dtype=float)
        mu = effective_peak_friction(eta, self.params)[2]
        below = mu - self.map.settings.tolerance
        if not np.isfinite(mu) or not self.map.lowest() < below:
            return eta

        def at(theta):
            cautious = self.map.cautious(theta)
            return _scale(eta, np.where(cautious < below, cautious / mu, 1.0)[:, None])

        # What the lap's envelope depends on, to the MPCC's resolution of 1e-3 (it keeps the
        # envelope while this stays).
        at.envelope_key = (id(self.map), self.map.version, round(float(mu), 3), round(float(eta[6]), 3))
        return at


def _scale(eta: np.ndarray, factor: np.ndarray) -> np.ndarray:
    """One ``eta`` per row of ``factor`` (a column): both axles' ``D`` times it, ``B`` divided."""
    out = np.tile(eta, (factor.shape[0], 1))
    out[:, _D] *= factor
    out[:, _B] /= factor
    return out
