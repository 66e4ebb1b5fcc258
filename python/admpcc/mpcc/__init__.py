"""The MPCC (paper eq. 5, SPEC §3): settings, stage formulation, generated C and the solver.

* :mod:`.settings`: :class:`MPCCConfig`, every option with its default.
* :mod:`.formulation`: the NLP stage by stage (:class:`~.formulation.StageNLP`).
* :mod:`.codegen`: the NLP as C, compiled once and cached.
* :mod:`.lanes`: the stage derivatives several stages per vector instruction.
* :mod:`.solver`: :class:`MPCC`, solved every control period with a warm start.
"""

from .settings import MPCCConfig
from .solver import MPCC, MPCCResult

__all__ = ["MPCC", "MPCCConfig", "MPCCResult"]
