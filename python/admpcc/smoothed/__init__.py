"""The smoothed problem ``P_j`` (paper eqs. 9-11): Newton solve, KKT matrix, IFT sensitivities.

* :mod:`.problem`: :class:`SmoothedProblem` on a bare NLP, :class:`SmoothedMPCC` its adapter to
  an :class:`admpcc.mpcc.MPCC`, and the solution :class:`PjSolution`.
* :mod:`.newton`: the primal-dual Newton iteration with its continuation (run in Rust).
* :mod:`.kkt`: the KKT matrix's pattern and Remark 1's check.
* :mod:`.sensitivities`: ``dz/dp`` by the implicit function theorem.
"""

from .._lazy import lazy

_EXPORTS = {"KKTMatrix": "kkt", "SingularKKT": "kkt", "NewtonFailure": "newton", "EPS1": "problem",
            "EPS2": "problem", "PjSolution": "problem", "SmoothedMPCC": "problem", "SmoothedProblem": "problem",
            "N_DIR": "sensitivities"}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy(globals(), _EXPORTS)
