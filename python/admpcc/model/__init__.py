"""The car and the road: vehicle parameters, ``eta``, the CasADi twin and the reference path.

* :mod:`.vehicle`: :class:`VehicleParams` (the paper's car), ``eta(mu)``, tyre friction; the
  formulas are the Rust core's.
* :mod:`.twin`: the same model in CasADi (the MPCC's), RK4 over a control period; imported
  on its own (``from admpcc.model.twin import build_model``) so that ``import admpcc`` does
  not load CasADi.
* :mod:`.reference`: the MPCC's centre line on a uniform arc-length grid.
* :mod:`.line`: the driving line through the corridor the MPCC linearises on (its optimisation
  loads CasADi and SciPy when a line is computed).
* :mod:`.envelope`: the viability envelope, the highest speed from which every later corner can
  be taken.
"""

from ..defaults import ETA_GT
from .reference import ReferencePath
from .vehicle import (
    ETA_NAMES,
    INPUT_NAMES,
    NETA,
    NU,
    NX,
    STATE_NAMES,
    VehicleParams,
    effective_peak_friction,
    eta_from_mu,
    peak_slip,
    slip_angles,
    tyre_friction,
)

__all__ = [
    "ETA_GT", "ETA_NAMES", "INPUT_NAMES", "NETA", "NU", "NX", "ReferencePath", "STATE_NAMES",
    "VehicleParams", "effective_peak_friction", "eta_from_mu", "peak_slip", "slip_angles", "tyre_friction",
]
