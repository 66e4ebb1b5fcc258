"""The controllers by name, configured from a scenario."""

from __future__ import annotations

from ..model import VehicleParams, eta_from_mu
from .ad_mpcc import ADMPCCController
from .ampcc import AMPCCController
from .diff_mpcc import DiffMPCCController
from .mpcc import MPCCController

CONTROLLERS = {"mpcc": MPCCController, "a-mpcc": AMPCCController, "diff-mpcc": DiffMPCCController,
               "ad-mpcc": ADMPCCController}
"""Every controller by its name (the command line's ``--controller``)."""


def make_controller(name: str, track, scenario, params: VehicleParams | None = None):
    """The controller ``name`` configured from the scenario's controller settings."""
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(CONTROLLERS)}")
    c = scenario.controller
    settings = {"solver": c.solver, "T_h": c.T_h, "dt": scenario.dt, "q": c.q, "params": params,
                "half_width": scenario.half_width}
    if name in ("a-mpcc", "ad-mpcc"):
        from ..grip import GripSettings

        settings.update(mhe_T=c.mhe.T, mhe_c=c.mhe.c, mhe_sigma=c.mhe.sigma, mhe_prior=c.mhe.prior,
                        grip=c.grip, grip_settings=GripSettings(margin=c.grip_margin))
    if name in ("diff-mpcc", "ad-mpcc"):
        settings.update(model=c.model, q_period=c.q_period)
    if name in ("mpcc", "diff-mpcc") and c.mu is not None:
        settings["eta"] = eta_from_mu(c.mu)
    return CONTROLLERS[name](track, **settings)
