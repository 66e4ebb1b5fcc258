"""The smoothed problem ``P_j`` (paper eqs. 9-11): Newton solve, KKT matrix, IFT sensitivities.

* :mod:`.problem`: :class:`SmoothedProblem` on a bare NLP, :class:`SmoothedMPCC` its adapter to
  an :class:`admpcc.mpcc.MPCC`, and the solution :class:`PjSolution`.
* :mod:`.newton`: the primal-dual Newton iteration with its continuation (run in Rust).
* :mod:`.kkt`: the KKT matrix's pattern and Remark 1's check.
* :mod:`.sensitivities`: ``dz/dp`` by the implicit function theorem.
"""

from .kkt import KKTMatrix, SingularKKT
from .newton import NewtonFailure
from .problem import EPS1, EPS2, PjSolution, SmoothedMPCC, SmoothedProblem
from .sensitivities import N_DIR

__all__ = ["EPS1", "EPS2", "KKTMatrix", "NewtonFailure", "N_DIR", "PjSolution", "SingularKKT",
           "SmoothedMPCC", "SmoothedProblem"]
