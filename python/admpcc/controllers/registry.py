"""The controllers by name, configured from a scenario."""

from __future__ import annotations

from ..model import VehicleParams
from .ad_mpcc import ADMPCCController
from .ampcc import AMPCCController
from .diff_mpcc import DiffMPCCController
from .mpcc import MPCCController

CONTROLLERS = {"mpcc": MPCCController, "a-mpcc": AMPCCController, "diff-mpcc": DiffMPCCController,
               "ad-mpcc": ADMPCCController}
"""Every controller by its name (the command line's ``--controller``)."""


def make_controller(name: str, track, scenario, params: VehicleParams | None = None):
    """The controller ``name`` on ``track`` with the scenario's controller settings and corridor."""
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(CONTROLLERS)}")
    return CONTROLLERS[name](track, scenario.controller, params, half_width=scenario.half_width)
