"""admpcc: Adaptive Differentiable Model Predictive Contouring Control for autonomous racing.

The user-level API: tracks, the surface, the simulators (the Rust core, ``admpcc._sim``), the
car, scenarios, controllers and races. Each concept of the paper has its own subpackage:
:mod:`admpcc.model` (the car, ``eta``, the CasADi twin, the reference path), :mod:`admpcc.mpcc`,
:mod:`admpcc.smoothed` (``P_j`` and its sensitivities), :mod:`admpcc.diff` (Algorithm 1),
:mod:`admpcc.estimation` (the MHE), :mod:`admpcc.grip`, :mod:`admpcc.paiml`,
:mod:`admpcc.controllers`; :mod:`admpcc.defaults` holds the constants of SPEC ("SPEC §N" in the
docstrings is section N of ``docs/spec.md``) and :mod:`admpcc.settings` what every settings
object shares.

The names below are imported on first use (:mod:`admpcc._lazy`): ``import admpcc`` loads
neither CasADi nor XGBoost, and no module of the package imports from this facade.
"""

from ._lazy import lazy
from ._version import __version__

_EXPORTS = {
    "BatchSim": "_sim", "Sim": "_sim", "SurfaceMap": "_sim", "Track": "_sim",
    "CONTROLLERS": "controllers", "Action": "controllers", "Observation": "controllers",
    "make_controller": "controllers", "ControllerSettings": "controllers",
    "ETA_GT": "defaults",
    "VehicleParams": "model", "effective_peak_friction": "model", "eta_from_mu": "model",
    "tyre_friction": "model",
    "run_race": "race",
    "BUILTIN_SCENARIOS": "scenarios", "Scenario": "scenarios", "load_scenario": "scenarios",
    "list_tracks": "tracks", "resolve_track": "tracks",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy(globals(), _EXPORTS)
