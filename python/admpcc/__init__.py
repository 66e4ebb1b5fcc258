"""admpcc: Adaptive Differentiable Model Predictive Contouring Control for autonomous racing.

The user-level API: tracks, the surface, the simulators (the Rust core, ``admpcc._sim``), the
car, scenarios, controllers and races. Each concept of the paper has its own subpackage:
:mod:`admpcc.model` (the car, ``eta``, the CasADi twin, the reference path), :mod:`admpcc.mpcc`,
:mod:`admpcc.smoothed` (``P_j`` and its sensitivities), :mod:`admpcc.diff` (Algorithm 1),
:mod:`admpcc.estimation` (the MHE), :mod:`admpcc.controllers`; :mod:`admpcc.defaults` holds the
constants of SPEC. CasADi is imported only by the parts that need it.
"""

__version__ = "0.1.0"

from ._sim import BatchSim, Sim, SurfaceMap, Track
from .controllers import CONTROLLERS, Action, Observation, make_controller
from .defaults import ETA_GT
from .model import VehicleParams, effective_peak_friction, eta_from_mu, tyre_friction
from .race import run_race
from .scenarios import BUILTIN_SCENARIOS, Scenario, load_scenario
from .tracks import list_tracks, resolve_track

__all__ = [
    "Action", "BUILTIN_SCENARIOS", "BatchSim", "CONTROLLERS", "ETA_GT", "Observation", "Scenario",
    "Sim", "SurfaceMap", "Track", "VehicleParams", "effective_peak_friction", "eta_from_mu",
    "list_tracks", "load_scenario", "make_controller", "resolve_track", "run_race",
    "tyre_friction",
]
