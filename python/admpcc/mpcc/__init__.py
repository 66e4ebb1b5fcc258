"""The MPCC (paper eq. 5, SPEC §3): settings, stage formulation, generated C and the solver.

* :mod:`.settings`: :class:`MPCCConfig`, every option with its default.
* :mod:`.formulation`: the NLP stage by stage (:class:`~.formulation.StageNLP`).
* :mod:`.codegen`: the NLP as C, compiled once and cached.
* :mod:`.lanes`: the stage derivatives several stages per vector instruction.
* :mod:`.solver`: :class:`MPCC`, solved every control period with a warm start.
"""

from .._lazy import lazy

_EXPORTS = {"MPCCConfig": "settings", "MPCC": "solver", "MPCCResult": "solver"}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy(globals(), _EXPORTS)
