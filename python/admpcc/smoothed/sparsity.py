"""Small bridges between CasADi's sparse functions and numpy/scipy."""

from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.sparse as sp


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
