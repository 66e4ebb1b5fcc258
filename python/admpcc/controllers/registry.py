"""The controllers by name, configured from a scenario."""

from __future__ import annotations

from ..model import VehicleParams
from .ampcc import AMPCCController
from .base import NotAvailableError
from .mpcc import MPCCController

CONTROLLERS = ("mpcc", "a-mpcc", "diff-mpcc", "ad-mpcc")


def make_controller(name: str, track, scenario, params: VehicleParams | None = None):
    """The controller ``name`` configured from the scenario's controller settings."""
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(CONTROLLERS)}")
    c = scenario.controller
    if name == "mpcc":
        return MPCCController(track, solver=c.solver, T_h=c.T_h, dt=scenario.dt, q=c.q, params=params,
                              half_width=scenario.half_width)
    if name == "a-mpcc":
        return AMPCCController(track, solver=c.solver, T_h=c.T_h, dt=scenario.dt, q=c.q, mhe_T=c.mhe.T,
                               mhe_c=c.mhe.c, mhe_sigma=c.mhe.sigma, params=params,
                               half_width=scenario.half_width)
    raise NotAvailableError(f"controller {name!r} is not available yet (implemented so far: 'mpcc', 'a-mpcc')")
