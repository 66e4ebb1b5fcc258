"""The paper's car (SPEC §1): parameters, road-surface parameters ``eta`` and tyre friction.

State ``x = [X, Y, phi, vx, vy, r, delta]`` (m, m, rad, m/s, m/s, rad/s, rad), input
``u = [ddelta, Fa]`` (steering rate rad/s, drive force N), road-surface parameters
``eta = [Dr, Cr, Br, Df, Cf, Bf, Ca]`` (rear then front Pacejka D, C, B, and the drive gain).
The formulas and the vehicle's parameters live in the Rust core (``admpcc._sim``).
"""

from __future__ import annotations

import numpy as np

from .. import _sim

STATE_NAMES = ("X", "Y", "phi", "vx", "vy", "r", "delta")
INPUT_NAMES = ("ddelta", "Fa")
ETA_NAMES = ("Dr", "Cr", "Br", "Df", "Cf", "Bf", "Ca")
NX, NU, NETA = len(STATE_NAMES), len(INPUT_NAMES), len(ETA_NAMES)


VehicleParams = _sim.VehicleParams
"""The paper's car: mass, inertia, geometry, resistances and actuator limits (SPEC §1), one
frozen record with keyword construction, ``replace(**changes)`` and ``field_names()``. Its field
list, defaults, units and validation are the Rust core's (``rust/sim/src/vehicle.rs``), written
once there. Below ``v_kin_hi`` the plant blends into a kinematic bicycle (fully kinematic below
``v_kin_lo``; ``vy`` and ``r`` relax to their kinematic values with time constant ``tau_kin``)
and below ``v_stop`` the resisting forces fade out; at ``vx >= v_kin_hi`` the model is exactly
the paper's."""


def slip_angles(x, params, atan2=np.arctan2):
    """Front and rear slip angles ``(alpha_f, alpha_r)`` of state ``x`` (rows along its first
    axis), rad, in the restoring convention: a positive slip angle produces a force towards the
    slip (SPEC §1). ``atan2``: numpy's, or CasADi's for symbolic states."""
    vx, vy, r, delta = x[3], x[4], x[5], x[6]
    return delta - atan2(vy + params.lf * r, vx), atan2(params.lr * r - vy, vx)


def peak_slip(C, B, tan=np.tan, factor: float = 1.0):
    """``factor`` times the slip angle of the magic formula's peak, ``tan(pi / (2 C)) / B``, rad."""
    return factor * tan(np.pi / (2 * C)) / B


def eta_from_mu(mu: float) -> np.ndarray:
    """``eta(mu_max)``: D = mu_max, C = 1.6411, B = 22.303 / (C mu_max) on both axles, Ca = 0.9459."""
    return _sim.eta_from_mu(float(mu))


def effective_peak_friction(eta, params: VehicleParams | None = None) -> tuple[float, float, float]:
    """The peak friction an ``eta`` implies: ``(D_f, D_r, load-weighted mean)``."""
    return _sim.effective_peak_friction(np.asarray(eta, dtype=float), params)


def tyre_friction(x, eta, params: VehicleParams | None = None) -> tuple[float, float]:
    """Tyre friction utilisation ``(mu_f, mu_r)`` = lateral force / axle load at state ``x``."""
    return _sim.tyre_friction(np.asarray(x, dtype=float), np.asarray(eta, dtype=float), params)
