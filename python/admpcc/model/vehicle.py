"""The paper's car (SPEC §1): parameters, road-surface parameters ``eta`` and tyre friction.

State ``x = [X, Y, phi, vx, vy, r, delta]`` (m, m, rad, m/s, m/s, rad/s, rad), input
``u = [ddelta, Fa]`` (steering rate rad/s, drive force N), road-surface parameters
``eta = [Dr, Cr, Br, Df, Cf, Bf, Ca]`` (rear then front Pacejka D, C, B, and the drive gain).
The formulas live in the Rust core (``admpcc._sim``); this module holds the configuration.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from .. import _sim

STATE_NAMES = ("X", "Y", "phi", "vx", "vy", "r", "delta")
INPUT_NAMES = ("ddelta", "Fa")
ETA_NAMES = ("Dr", "Cr", "Br", "Df", "Cf", "Bf", "Ca")
NX, NU, NETA = len(STATE_NAMES), len(INPUT_NAMES), len(ETA_NAMES)


@dataclass(frozen=True)
class VehicleParams:
    """Vehicle parameters; defaults are the paper's car.

    ``delta_max``, ``ddelta_max`` and ``accel_max`` are the actuator limits
    (|Fa| <= accel_max * m). Below ``v_kin_hi`` the plant blends into a kinematic bicycle
    (fully kinematic below ``v_kin_lo``; ``vy`` and ``r`` relax to their kinematic values with
    time constant ``tau_kin``) and below ``v_stop`` the resisting forces fade out so a stopped car
    stays stopped; at ``vx >= v_kin_hi`` the model is exactly the paper's.
    """

    m: float = 1225.887
    Iz: float = 1560.3729
    lf: float = 0.88392
    lr: float = 1.50876
    Cr0: float = 2.3451
    Cr2: float = 0.0095
    g: float = 9.81
    delta_max: float = 0.4189
    ddelta_max: float = 0.4
    accel_max: float = 3.5
    v_kin_lo: float = 0.5
    v_kin_hi: float = 1.5
    v_stop: float = 0.5
    tau_kin: float = 0.05

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise TypeError(f"VehicleParams.{f.name} must be a number, got {type(value).__name__}")
        # The Rust core owns the validation rules; run them once here for an early, named error.
        _sim.eta_from_mu(1.0)
        _sim.effective_peak_friction(_sim.eta_from_mu(1.0), self)

    @property
    def L(self) -> float:
        """Wheelbase lf + lr, m."""
        return self.lf + self.lr

    @property
    def fa_max(self) -> float:
        """Drive/brake force limit, N."""
        return self.accel_max * self.m

    def axle_loads(self) -> tuple[float, float]:
        """Static loads (Fz_f, Fz_r), N."""
        return self.m * self.g * self.lr / self.L, self.m * self.g * self.lf / self.L


def eta_from_mu(mu: float) -> np.ndarray:
    """``eta(mu_max)``: D = mu_max, C = 1.6411, B = 22.303 / (C mu_max) on both axles, Ca = 0.9459."""
    return _sim.eta_from_mu(float(mu))


def effective_peak_friction(eta, params: VehicleParams | None = None) -> tuple[float, float, float]:
    """The peak friction an ``eta`` implies: ``(D_f, D_r, load-weighted mean)``."""
    return _sim.effective_peak_friction(np.asarray(eta, dtype=float), params)


def tyre_friction(x, eta, params: VehicleParams | None = None) -> tuple[float, float]:
    """Tyre friction utilisation ``(mu_f, mu_r)`` = lateral force / axle load at state ``x``."""
    return _sim.tyre_friction(np.asarray(x, dtype=float), np.asarray(eta, dtype=float), params)
