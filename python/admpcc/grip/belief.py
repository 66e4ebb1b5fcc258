"""What an adaptive controller plans with: the MHE's estimate, lowered ahead where the map is
cautious.

Each stage of the MPCC's horizon (and each point of the viability envelope) is planned with the
smaller of the MHE's current peak friction and the map's cautious value where that stage is
(:meth:`GripMap.cautious`), where the map's is lower by more than ``GripSettings.tolerance``.
With ``caution = "build-up"`` each is also held at or under the grip the map has verified there
plus one step, over the envelope's share (``max(mu_floor, verified + build_up) /
profile_factor``; ``mu_floor / profile_factor`` where nothing is verified): the car never uses more
grip than it has felt by more than the step, and each pass verifies a little more.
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

    def __init__(self, length_m: float, params, settings: GripSettings = GripSettings(),
                 profile_factor: float = 1.0):
        self.map = GripMap(length_m, settings)
        self.params, self.profile_factor = params, float(profile_factor)
        self._last = None  # (time, state, theta) of the last observation
        self._cap, self._cap_version = None, 0  # the build-up's cap per cell, and its changes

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
        lower = bool(np.isfinite(mu) and self.map.lowest() < below)
        cap = self.cap() if self.map.settings.caution == "build-up" and np.isfinite(mu) else None
        if not lower and (cap is None or not np.any(cap < mu)):
            return eta

        def at(theta):
            factor = np.ones(np.shape(theta))
            if lower:
                cautious = self.map.cautious(theta)
                factor = np.where(cautious < below, cautious / mu, 1.0)
            if cap is not None:
                factor = np.minimum(factor, cap[self.map.cell(theta)] / mu)
            return _scale(eta, factor[:, None])

        # What the lap's envelope depends on, to the MPCC's resolution of 1e-3 (it keeps the
        # envelope while this stays).
        at.envelope_key = (id(self.map), self.map.version, self._cap_version, round(float(mu), 3),
                           round(float(eta[6]), 3))
        return at

    def cap(self) -> np.ndarray:
        """The build-up's highest peak friction per map cell (module docstring), to 0.01."""
        s = self.map.settings
        verified = self.map.verified()
        used = np.where(np.isfinite(verified), np.maximum(s.mu_floor, verified + s.build_up), s.mu_floor)
        cap = np.round(used / self.profile_factor, 2)
        if self._cap is None or not np.array_equal(cap, self._cap):
            self._cap, self._cap_version = cap, self._cap_version + 1
        return self._cap


def _scale(eta: np.ndarray, factor: np.ndarray) -> np.ndarray:
    """One ``eta`` per row of ``factor`` (a column): both axles' ``D`` times it, ``B`` divided."""
    out = np.tile(eta, (factor.shape[0], 1))
    out[:, _D] *= factor
    out[:, _B] /= factor
    return out
