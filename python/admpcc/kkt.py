"""The KKT matrix ``K`` of the smoothed MPCC ``P_j`` (:mod:`admpcc.sensitivity`): pattern, solves.

``K = [[H + sum_i sigma_i grad h_in,i grad h_in,i' + eps2 I, J_eq'], [J_eq, 0]]`` with ``H`` the
Hessian of the Lagrangian (the solver's ``nlp_hess_l``), ``sigma`` the barrier weights of the
inequality rows of ``g`` and of the bounds of ``z`` (``eps1 / h_in^2`` in the exact ``K``) and
``J_eq`` the equality rows of the solver's ``nlp_jac_g``. The sparsity pattern is fixed and built
once; an assembly is one ``bincount`` of the nonzeros into it.

Solves: with the problem's stage structure, by the Riccati recursion of the Rust core
(:class:`admpcc._sim.StageKKT`: stage-wise dense blocks, one step of iterative refinement;
measured on 77 matrices of a label, 60 us a factorisation and solve against 220 us for the
general route below, and the same accuracy). Where a stage's reduced input Hessian is singular
(or without the structure): ``K`` is symmetrically equilibrated (rows and columns divided by the
square root of their largest entry: the barrier terms of active bounds make the raw condition
number ~1e16, the equilibrated one 1e2-1e4) and factorised by CasADi's sparse QR (0.15 ms a
factorisation and solve here, SuperLU 0.35 ms). :meth:`KKTMatrix.check` is the paper's Remark 1 made a test: the
IFT solve carries one extra random right-hand side whose ``|K| |x| / |b|`` estimates the
condition number; a non-finite solution, an estimate above ``1e10`` or a relative residual
above ``1e-8`` raises :class:`SingularKKT`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.sparse as sp

from . import _sim

_COND_MAX = 1e10  # largest condition estimate of the equilibrated K accepted as regular
_RESIDUAL_MAX = 1e-8  # largest relative residual of a solve accepted


class SingularKKT(RuntimeError):
    """``K`` is singular or too ill-conditioned for its solve to be trusted (paper Remark 1)."""


class Buffered:
    """A CasADi Function called through preallocated numpy buffers (no per-call conversions)."""

    def __init__(self, fn: ca.Function):
        self.args = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self.res = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        self._buf, self._eval = fn.buffer()
        for i, a in enumerate(self.args):
            self._buf.set_arg(i, memoryview(a))
        for i, a in enumerate(self.res):
            self._buf.set_res(i, memoryview(a))

    def __call__(self, *args):
        for a, v in zip(self.args, args):
            a[:] = v
        self._eval()
        return [r.copy() for r in self.res]


def entries(sparsity: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    """Row and column of each nonzero, in CasADi's (CSC) nonzero order."""
    col = np.repeat(np.arange(sparsity.size2()), np.diff(np.array(sparsity.colind())))
    return np.array(sparsity.row()), col


def csc(sparsity: ca.Sparsity) -> sp.csc_matrix:
    """An all-zero scipy matrix with CasADi's pattern (its ``data`` takes the nonzeros)."""
    row, _ = entries(sparsity)
    return sp.csc_matrix((np.zeros(row.size), row, np.array(sparsity.colind())), shape=sparsity.shape)


class KKTMatrix:
    """``K`` for the patterns of ``nlp_jac_g`` and ``nlp_hess_l``, the equality rows ``eq`` and
    inequality rows ``rows`` of ``g``, the bounded variables ``bounded`` (with repeats for two
    bounds), ``n_rhs`` right-hand sides of the multi-column solve and the NLP's ``stages``
    (``MPCC.nlp()["layout"]["stages"]``; ``None``: the QR alone)."""

    def __init__(self, jac_sp: ca.Sparsity, hess_sp: ca.Sparsity, eq, rows, bounded, eps2: float,
                 n_rhs: int, stages: dict | None = None):
        nz, neq = jac_sp.size2(), len(eq)
        nw = nz + neq
        self.nz, self.eps2, self._bounded, self._n_in = nz, eps2, np.asarray(bounded), len(rows)
        jrow, jcol = entries(jac_sp)
        hrow, hcol = entries(hess_sp)
        # The solver's Hessian is a full symmetric matrix (FATROP) or one triangle (IPOPT).
        self._hused = np.flatnonzero(hrow >= hcol) if hess_sp.is_symmetric() else np.arange(hrow.size)
        hrow, hcol = hrow[self._hused], hcol[self._hused]
        self._hoff = np.flatnonzero(hrow != hcol)
        eq_index = np.full(jac_sp.size1(), -1)
        eq_index[eq] = np.arange(neq)
        self.jeq = np.flatnonzero(eq_index[jrow] >= 0)  # nonzeros of J on equality rows
        pairs = [np.meshgrid(nzs, nzs, indexing="ij") for nzs in
                 (np.flatnonzero(jrow == row) for row in rows)]
        self._outer = (np.concatenate([a.ravel() for a, _ in pairs]),
                       np.concatenate([b.ravel() for _, b in pairs]),
                       np.concatenate([np.full(a.size, k) for k, (a, _) in enumerate(pairs)]))
        a, b, _ = self._outer
        erow = nz + eq_index[jrow[self.jeq]]
        rows_k = np.concatenate([hrow, hcol[self._hoff], jcol[a], np.arange(nz), erow, jcol[self.jeq]])
        cols_k = np.concatenate([hcol, hrow[self._hoff], jcol[b], np.arange(nz), jcol[self.jeq], erow])
        unique, self._slot = np.unique(cols_k * nw + rows_k, return_inverse=True)
        indptr = np.searchsorted(unique // nw, np.arange(nw + 1))
        self.K = sp.csc_matrix((np.zeros(unique.size), unique % nw, indptr), shape=(nw, nw))
        self._kcol = unique // nw
        kmx = ca.MX.sym("K", ca.Sparsity(nw, nw, indptr.tolist(), (unique % nw).tolist()))
        self._linsol = {n: Buffered(ca.Function("kkt_solve", [kmx, rhs], [ca.solve(kmx, rhs, "qr")]))
                        for n, rhs in ((1, ca.MX.sym("b", nw)), (n_rhs, ca.MX.sym("B", nw, n_rhs)))}
        self.probe = np.random.default_rng(0).standard_normal(nw)
        self._stagewise = None if stages is None else _sim.StageKKT(
            nw, self.K.indptr, self.K.indices, stages["offsets"], stages["nx"],
            nz + eq_index[stages["dynamics"]], nz + eq_index[stages["initial"]])

    def assemble(self, hnz: np.ndarray, jnz: np.ndarray, sigma: np.ndarray) -> None:
        """``K`` from the solver's Hessian and Jacobian nonzeros and the barrier weights ``sigma``
        (rows of ``g``, then bounds)."""
        a, b, k = self._outer
        hnz = hnz[self._hused]
        diag = self.eps2 + np.bincount(self._bounded, sigma[self._n_in:], self.nz)
        vals = np.concatenate([hnz, hnz[self._hoff], sigma[k] * jnz[a] * jnz[b], diag,
                               jnz[self.jeq], jnz[self.jeq]])
        self.K.data[:] = np.bincount(self._slot, weights=vals, minlength=self.K.nnz)

    def _equilibration(self):
        K = self.K
        colmax = np.maximum.reduceat(np.abs(K.data), K.indptr[:-1])
        scale = 1.0 / np.sqrt(np.where(colmax > 0, colmax, 1.0))
        return scale, K.data * scale[K.indices] * scale[self._kcol]

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``K^-1 rhs`` for the last assembled ``K`` (``rhs``: one column or ``n_rhs``)."""
        if self._stagewise is not None:
            try:
                return self._stagewise.solve(self.K.data, rhs)
            except ArithmeticError:  # a singular stage block: K may still be regular
                pass
        return self.solve_qr(rhs)

    def solve_qr(self, rhs: np.ndarray) -> np.ndarray:
        """``solve`` by the equilibrated sparse QR of the whole ``K``."""
        scale, scaled = self._equilibration()
        s = scale if rhs.ndim == 1 else scale[:, None]
        x = self._linsol[1 if rhs.ndim == 1 else rhs.shape[1]](scaled, (s * rhs).ravel(order="F"))[0]
        return s * x.reshape(rhs.shape, order="F")

    def check(self, rhs: np.ndarray, x: np.ndarray) -> float:
        """Remark 1: the condition estimate of ``K x = rhs`` (last column: ``probe``), or
        :class:`SingularKKT` when the solve cannot be trusted."""
        if not np.all(np.isfinite(x)):
            raise SingularKKT("KKT matrix is singular: non-finite solution")
        scale, scaled = self._equilibration()
        # Of the equilibrated system K_s (x / scale) = scale * rhs, for the random column.
        ks_norm = np.bincount(self._kcol, weights=np.abs(scaled)).max()
        condition = float(ks_norm * np.abs(x[:, -1] / scale).sum() / np.abs(scale * rhs[:, -1]).sum())
        K = self.K
        err = np.linalg.norm(K @ x - rhs) / (np.linalg.norm(K.data) * np.linalg.norm(x) + np.linalg.norm(rhs))
        if not (condition < _COND_MAX and err < _RESIDUAL_MAX):
            raise SingularKKT(f"KKT matrix is ill-conditioned: condition estimate {condition:.1e}, "
                              f"relative residual {err:.1e}")
        return condition
