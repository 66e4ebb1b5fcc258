"""Estimating the road: the moving-horizon estimator of ``eta`` (paper eq. 4, SPEC §4).

* :mod:`.settings`: :class:`MHEConfig`, the estimator's settings.
* :mod:`.mhe`: :class:`MHE`, updated once per control period.
* :mod:`.identification`: its identification cases on the Rust plant (``admpcc mhe check``).
"""

from ..defaults import MHE_MULTI, MHE_SINGLE
from .identification import drive
from .mhe import MHE
from .settings import MHEConfig

__all__ = ["MHE", "MHEConfig", "MHE_MULTI", "MHE_SINGLE", "drive"]
