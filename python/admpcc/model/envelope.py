"""The viability envelope: the highest speed at each point of the lap from which every later
corner can still be taken, under a believed road (``eta``).

The corner speed on a line of curvature ``kappa`` is ``min(sqrt(a_lat / |kappa|),
kappa_rate / |kappa'|)``: lateral grip, and the steering rate, which changes the path's
curvature at most at ``kappa_rate = ddelta_max / L`` per second. It is propagated backwards at
the deceleration ``a_brake``: ``v_i^2 = min_{j >= i} (v_j^2 + 2 a_brake (s_j - s_i))``, a
reversed running minimum over two laps so that the wrap-around is included
(:func:`speed_envelope`). The MPCC holds its plans under it (its speed rows, on the driving line
of :mod:`admpcc.model.line`, with ``profile_factor`` of the grip, of full braking and of the
steering rate) and the crash explanation compares the car's speed with it; both take it from
:class:`Envelope`.
"""

from __future__ import annotations

import math

import numpy as np


def speed_envelope(s: np.ndarray, length: float, kappa: np.ndarray, dkappa: np.ndarray | None,
                   a_lat: float, a_brake: float, kappa_rate: float | None, v_cap: float) -> np.ndarray:
    """The envelope (module docstring) at the points ``s`` (arc length, increasing, one lap of
    ``length``) of a line with curvature ``kappa`` and its derivative ``dkappa`` (None, or
    ``kappa_rate`` None: no steering-rate term), capped at ``v_cap``."""
    v2 = np.minimum(a_lat / np.maximum(np.abs(kappa), 1e-9), v_cap**2)
    if dkappa is not None and kappa_rate is not None:
        v2 = np.minimum(v2, (kappa_rate / np.maximum(np.abs(dkappa), 1e-12)) ** 2)
    s2 = np.concatenate([s, s + length])
    c = np.tile(v2, 2) + 2 * a_brake * s2
    v2_safe = np.minimum.accumulate(c[::-1])[::-1] - 2 * a_brake * s2
    return np.sqrt(v2_safe[: s.size])


def braking_speed(ref, a_lat: float, a_brake: float, v_cap: float) -> np.ndarray:
    """The envelope of the centre line ``ref`` itself (:class:`admpcc.model.ReferencePath`, on
    its grid), without the steering-rate term."""
    kappa = ref.dx * ref.ddy - ref.dy * ref.ddx
    return speed_envelope(ref.theta, ref.length, kappa, None, a_lat, a_brake, None, v_cap)


def viability_envelope(ref, line: dict | None, mu, ca: float, params, ddelta_max: float,
                       accel_max: float, profile_factor: float, v_cap: float) -> np.ndarray:
    """The envelope (m/s, on ``ref``'s grid) on the driving ``line``
    (:func:`admpcc.model.line.driving_line`; None: on the centre line, without the
    steering-rate term) with ``profile_factor`` of the peak friction ``mu`` (the weaker axle's;
    one value or one per grid point), of full braking ``ca accel_max`` and of the steering
    rate's curvature rate ``ddelta_max / L``, capped at ``v_cap``."""
    a_lat, a_brake = profile_factor * mu * params.g, profile_factor * ca * accel_max
    if line is None:
        return braking_speed(ref, a_lat, a_brake, v_cap)
    rate = profile_factor * ddelta_max / (params.lf + params.lr)
    return speed_envelope(line["s"], line["s_length"], line["kappa"], line["dkappa"], a_lat,
                          a_brake, rate, v_cap)


class Envelope:
    """The envelope an MPCC configuration (:class:`admpcc.mpcc.MPCCConfig`: ``profile_factor``,
    ``v_max`` and the actuator limits) holds its plans under on ``ref`` and its driving ``line``
    (None: the centre line), per believed ``eta``; one per ``eta`` is kept, to the resolution of
    1e-3 in friction and drive gain."""

    def __init__(self, ref, line: dict | None, params, config):
        self.ref, self.line, self.params = ref, line, params
        limits = config.limits(params)
        self._args = (limits["ddelta_max"], limits["accel_max"], config.profile_factor, config.v_max)
        self._cache: dict[tuple[float, float], np.ndarray] = {}

    def __call__(self, eta) -> np.ndarray:
        """The envelope (m/s, on ``ref``'s grid) under ``eta``: one (7,) for the whole lap, or one
        per grid point (``(ref.theta.size, 7)``, the friction where each corner and each braking
        zone is; braking then at the lap's lowest ``Ca``); all NaN when ``eta`` is not finite."""
        eta = np.asarray(eta, dtype=float)
        if eta.ndim == 2:
            mu = np.round(np.minimum(eta[:, 0], eta[:, 3]), 3)
            gain = round(float(np.min(eta[:, 6])), 3)
            if not (np.all(np.isfinite(mu)) and np.isfinite(gain)):
                return np.full(self.ref.theta.size, np.nan)
            return self._compute(mu, gain)
        key = (round(float(min(eta[0], eta[3])), 3), round(float(eta[6]), 3))
        if not (math.isfinite(key[0]) and math.isfinite(key[1])):
            return np.full(self.ref.theta.size, np.nan)
        if key not in self._cache:
            self._cache[key] = self._compute(*key)
        return self._cache[key]

    def at(self, theta: float, eta) -> float | None:
        """The envelope at ``theta`` under one ``eta``, without the rounding of the cache; None
        where ``eta`` gives no positive friction and drive gain."""
        mu, ca = float(min(eta[0], eta[3])), float(eta[6])
        if not (math.isfinite(mu) and math.isfinite(ca) and mu > 0 and ca > 0):
            return None
        return float(self.ref.sample(self._compute(mu, ca), theta))

    def _compute(self, mu, gain: float) -> np.ndarray:
        return viability_envelope(self.ref, self.line, mu, gain, self.params, *self._args)
