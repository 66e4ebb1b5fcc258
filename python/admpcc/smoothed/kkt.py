"""The KKT matrix ``K`` of the smoothed problem ``P_j``: its fixed pattern and Remark 1's test.

``K = [[H + sum_i sigma_i grad h_in,i grad h_in,i' + eps2 I, J_eq'], [J_eq, 0]]`` with ``H`` the
Hessian of the Lagrangian (the solver's ``nlp_hess_l``), ``sigma`` the barrier weights of the
inequality rows of ``g`` and of the bounds of ``z`` (``eps1 / h_in^2`` in the exact ``K``) and
``J_eq`` the equality rows of the solver's ``nlp_jac_g``. The sparsity pattern is fixed and built
once, with the slot in it of every term of an assembly.

Assembly and solves are the Rust core's (:class:`admpcc._sim.KKT`), which the Newton iteration
(:mod:`admpcc.smoothed.newton`) uses directly: the Riccati recursion over the NLP's stages
(dense blocks, one step of iterative refinement; a dense LU where a stage block is singular),
which also tells whether ``K`` has the inertia of a minimum (every stage's reduced input Hessian
positive definite, the test of the Newton iteration's inertia correction).
:meth:`KKTMatrix.assemble` and :meth:`KKTMatrix.solve` reach the same from Python, for checks.
:meth:`KKTMatrix.trust` is the paper's Remark 1 made a test: the IFT solve carries one extra
random right-hand side whose ``|K| |x| / |b|`` estimates the condition number; a non-finite
solution, an estimate above ``1e10`` or a relative residual (backward error) of the
equilibrated system above ``1e-8`` raises :class:`SingularKKT`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.sparse as sp

from .. import _sim
from .sparsity import entries

_COND_MAX = 1e10  # largest condition estimate of the equilibrated K accepted as regular
_RESIDUAL_MAX = 1e-8  # largest relative residual of a solve (equilibrated) accepted


SingularKKT = _sim.SingularKKT  # K singular or too ill-conditioned for its solve to be trusted (Remark 1)


class KKTMatrix:
    """``K`` for the patterns of ``nlp_jac_g`` and ``nlp_hess_l``, the equality rows ``eq`` and
    inequality rows ``rows`` of ``g``, the bounded variables ``bounded`` (with repeats for two
    bounds) and the NLP's ``stages`` (``MPCC.nlp()["layout"]["stages"]``); ``rust`` is the
    Rust core's ``K`` (:class:`admpcc._sim.KKT`)."""

    def __init__(self, jac_sp: ca.Sparsity, hess_sp: ca.Sparsity, eq, rows, bounded, eps2: float,
                 stages: dict):
        nz, neq = jac_sp.size2(), len(eq)
        nw = nz + neq
        jrow, jcol = entries(jac_sp)
        hrow, hcol = entries(hess_sp)
        # The solver's Hessian is a full symmetric matrix (FATROP) or one triangle (IPOPT).
        hused = np.flatnonzero(hrow >= hcol) if hess_sp.is_symmetric() else np.arange(hrow.size)
        hrow, hcol = hrow[hused], hcol[hused]
        hoff = np.flatnonzero(hrow != hcol)
        eq_index = np.full(jac_sp.size1(), -1)
        eq_index[eq] = np.arange(neq)
        self.jeq = np.flatnonzero(eq_index[jrow] >= 0)  # nonzeros of J on equality rows
        pairs = [np.meshgrid(nzs, nzs, indexing="ij") for nzs in
                 (np.flatnonzero(jrow == row) for row in rows)]
        a, b, k = (np.concatenate([a.ravel() for a, _ in pairs]), np.concatenate([b.ravel() for _, b in pairs]),
                   np.concatenate([np.full(a.size, k) for k, (a, _) in enumerate(pairs)]))
        erow = nz + eq_index[jrow[self.jeq]]
        # The order of admpcc._sim.KKT's values: see its Assembly.
        rows_k = np.concatenate([hrow, hcol[hoff], jcol[a], np.arange(nz), erow, jcol[self.jeq]])
        cols_k = np.concatenate([hcol, hrow[hoff], jcol[b], np.arange(nz), jcol[self.jeq], erow])
        unique, slot = np.unique(cols_k * nw + rows_k, return_inverse=True)
        indptr = np.searchsorted(unique // nw, np.arange(nw + 1))
        self.K = sp.csc_matrix((np.zeros(unique.size), unique % nw, indptr), shape=(nw, nw))
        self.probe = np.random.default_rng(0).standard_normal(nw)
        pattern = {"dim": nw, "indptr": self.K.indptr, "indices": self.K.indices, "offsets": stages["offsets"],
                   "nx": stages["nx"], "dynamics": nz + eq_index[stages["dynamics"]],
                   "initial": nz + eq_index[stages["initial"]]}
        self.rust = _sim.KKT(pattern, {"hused": hused, "hoff": hoff, "outer_a": a, "outer_b": b, "outer_k": k,
                                       "bounded": np.asarray(bounded), "nz": nz, "eps2": eps2, "jeq": self.jeq,
                                       "slot": slot})

    def assemble(self, hnz: np.ndarray, jnz: np.ndarray, sigma: np.ndarray) -> None:
        """``K`` from the solver's Hessian and Jacobian nonzeros and the barrier weights ``sigma``
        (rows of ``g``, then bounds)."""
        self.K.data[:] = self.rust.assemble(hnz, jnz, sigma)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``K^-1 rhs`` for the last assembled ``K`` (``rhs``: one or several columns)."""
        return self.rust.solve(self.K.data, rhs)

    @staticmethod
    def trust(x: np.ndarray, condition: float, err: float) -> float:
        """Remark 1: ``condition``, or :class:`SingularKKT` where the solve ``x`` of condition
        estimate ``condition`` (of the equilibrated ``K``, for the random last column ``probe``)
        and relative residual ``err`` (``_sim.KKT.check``'s numbers) cannot be trusted."""
        if not np.all(np.isfinite(x)):
            raise SingularKKT("KKT matrix is singular: non-finite solution")
        if not (condition < _COND_MAX and err < _RESIDUAL_MAX):
            raise SingularKKT(f"KKT matrix is ill-conditioned: condition estimate {condition:.1e}, "
                              f"relative residual {err:.1e}")
        return condition
