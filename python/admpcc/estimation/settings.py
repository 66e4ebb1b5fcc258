"""Settings of the MHE (SPEC §4): one frozen dataclass, each field with its default."""

from __future__ import annotations

from dataclasses import dataclass

from .. import settings as check
from ..defaults import MHE_DEFAULT, MHE_PRIORS


@dataclass(frozen=True)
class MHEConfig:
    """How :class:`admpcc.estimation.MHE` estimates ``eta`` (its module docstring explains each
    choice). The control period and the model's sub-steps are the MPCC's, not settings here."""

    T: int = MHE_DEFAULT["T"]
    """Window, samples (SPEC §4: 10 on one surface, 5 on several; the defaults of ``T``, ``c`` and
    ``sigma`` are :data:`admpcc.defaults.MHE_DEFAULT`). The cost sums the residuals
    ``tau = 1 .. T-1``, so it needs two samples at least."""
    c: float = MHE_DEFAULT["c"]
    """Forgetting factor in (0, 1] (SPEC §4: 0.8 on one surface, 0.6 on several)."""
    sigma: float = MHE_DEFAULT["sigma"]
    """Weight of the prior (SPEC §4: 1.0 on one surface, 0.2 on several)."""
    prior: str = "paper"
    """The prior's centre: ``"paper"`` (``eta_gt``, eq. 4), ``"identified"`` (the last estimate
    made where a tyre worked near its peak) or ``"map"`` (that, moved to the friction map's value
    where the car is; needs the grip map)."""
    iters: int = 3
    """Gauss-Newton iterations per update: bounds the update time."""
    accel_scale: float = 0.05 * 9.81
    """Acceleration error, m/s^2, that one unit of the weighted state residual stands for (``W``):
    sets how much the data outweighs the prior (0.05 g, the module docstring's table)."""
    v_min: float = 2.0
    """Samples slower than this, m/s, are left out: the model's validity limit (SPEC §1)."""
    identified_utilisation: float = 0.8
    """With ``prior = "identified"``: a tyre working at this share of the estimate's peak or
    more makes the estimate the prior's new centre."""

    def __post_init__(self):
        check.check_fields(self, {
            "T": check.integer(2), "c": check.share, "sigma": check.non_negative,
            "prior": check.one_of(*MHE_PRIORS), "iters": check.integer(), "accel_scale": check.positive,
            "v_min": check.non_negative, "identified_utilisation": check.share,
        })
