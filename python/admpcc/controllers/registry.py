"""The controllers by name, configured from a scenario."""

from __future__ import annotations

from ..model import VehicleParams
from .ad_mpcc import ADMPCCController
from .ampcc import AMPCCController
from .diff_mpcc import DiffMPCCController
from .mpcc import MPCCController
from .oracle import OracleController

CONTROLLERS = {"mpcc": MPCCController, "a-mpcc": AMPCCController, "diff-mpcc": DiffMPCCController,
               "ad-mpcc": ADMPCCController, "oracle": OracleController}
"""Every controller by its name (the command line's ``--controller``); ``oracle`` is the MPCC
told the true surface, a reference rather than a controller a car could run."""


def make_controller(name: str, track, scenario, params: VehicleParams | None = None):
    """The controller ``name`` on ``track`` with the scenario's controller settings and corridor."""
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(CONTROLLERS)}")
    return CONTROLLERS[name].from_scenario(track, scenario, params)
