"""The sensitivities of a ``P_j`` solution by the implicit function theorem (paper eq. 11).

At a solution ``w = (z, lam)`` of ``r(w; p) = 0`` (:mod:`admpcc.smoothed.problem`),
``dw/dp = -K^-1 dr/dp``. ``K`` is the Newton iteration's (the Rust core assembles and factors
it, :meth:`admpcc.smoothed.newton.Newton.sensitivities`); ``dr/dp`` is a small SX Function built
here for every parameter but ``eta`` (held fixed, it enters only the dynamics, the expensive part
to differentiate). The directions are ``q`` (3), ``x0`` (7) and ``theta0`` (1): ``N_DIR``.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from .sparsity import Buffered, csc

N_DIR = 11
"""Parameter directions of the sensitivities: ``q`` (3), ``x0`` (7), ``theta0`` (1)."""

THETA_STEP = 1e-6
"""Step, m, of the forward difference of the reference linearisation in ``theta0``."""


class IFT:
    """``dz/d(q, x0, theta0)`` and the re-centring shift of solutions of ``problem``
    (a :class:`admpcc.smoothed.problem.SmoothedProblem`), whose NLP is ``nlp``."""

    def __init__(self, problem, nlp: dict, bounds):
        self.problem = problem
        pb, layout = problem, problem.layout
        lbg, ubg, lbx, ubx = bounds
        z, lam = ca.SX.sym("z", pb.nz), ca.SX.sym("lam", pb.neq)
        p, zc = ca.SX.sym("p", nlp["p"].numel()), ca.SX.sym("zc", pb.nz)
        f, g = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]]).expand()(z, p)
        up, lo, xl, xu = pb.inequalities
        h_in = ca.vertcat(g[up.tolist()] - ubg[up], lbg[lo] - g[lo.tolist()],
                          lbx[xl] - z[xl.tolist()], z[xu.tolist()] - ubx[xu])
        h_eq = g[pb.eq_rows.tolist()] - pb.eq_rhs
        f_bar = f - pb.eps1 * ca.sum1(ca.log(-h_in)) + pb.eps2 / 2 * ca.sumsqr(z - zc)
        r = ca.vertcat(ca.gradient(f_bar + ca.dot(lam, h_eq), z), h_eq)
        self.p_cols = np.setdiff1d(np.arange(p.numel()), layout["p_eta"])
        fn = ca.Function("kkt_p", [z, lam, p, zc], [ca.jacobian(r, p[self.p_cols.tolist()])])
        self._rp, self._rp_matrix = Buffered(fn), csc(fn.sparsity_out(0))
        # q and x0 are copied into p, so their columns of dr/dp are columns of _rp_matrix: the
        # slots of their nonzeros, and where each goes in the right-hand sides (row, direction
        # 0-9), which are one buffer: the copied entries are rewritten in place each time (the
        # rest of their columns stays zero), and the probe column is constant.
        at = {c: k for k, c in enumerate(self.p_cols)}
        cols = [at[c] for c in (*layout["p_q"], *layout["p_x0"])]
        ptr = self._rp_matrix.indptr
        slots = [np.arange(ptr[c], ptr[c + 1]) for c in cols]
        slot = np.concatenate(slots)
        direction = np.repeat(np.arange(len(cols)), [s.size for s in slots])
        self._copied = (slot, self._rp_matrix.indices[slot] * (N_DIR + 2) + direction)
        self._rhs = np.zeros((pb.nz + pb.neq, N_DIR + 2))
        self._rhs[:, N_DIR + 1] = pb.kkt.probe
        self._moves = np.zeros((self.p_cols.size, 2))

    def differentiate(self, sol):
        """``sol`` with ``dz``, ``dlam``, ``shift``, ``lam_shift`` and ``condition`` (see
        :class:`admpcc.smoothed.PjSolution`); raises :class:`admpcc.smoothed.SingularKKT` where
        ``K`` is singular or ill-conditioned (Remark 1)."""
        t1 = time.perf_counter()
        pb, a, rhs, moves = self.problem, self._rp_matrix, self._rhs, self._moves
        x0, theta0, q, eta, z_prev, on_g, jnz, d = sol.problem
        z, p, cols = sol.z, sol.p, self.p_cols
        a.data[:] = self._rp(z, sol.lam, p, z_prev)[0]
        # The right-hand sides: dr/d(q, x0, theta0), the re-centring shift, the probe.
        slot, flat = self._copied
        rhs.ravel()[flat] = a.data[slot]
        moves[:, 0] = self.theta_column(x0, theta0, q, eta, z_prev, p)
        # Re-centred at z: the linearisation moves along z, the proximal term's centre to z.
        np.subtract(pb.parameters(x0, theta0, q, eta, z)[cols], p[cols], out=moves[:, 1])
        rhs[:, N_DIR - 1:N_DIR + 1] = a @ moves
        rhs[: pb.nz, N_DIR] -= pb.eps2 * (z - z_prev)
        x, condition, err = pb.newton.sensitivities(z, p, on_g, jnz, d, rhs)
        sol.condition = pb.kkt.trust(x, condition, err)
        np.negative(x, out=x)  # dw/dp = -K^-1 dr/dp
        sol.dz, sol.dlam = x[: pb.nz, :N_DIR], x[pb.nz:, :N_DIR]
        sol.shift, sol.lam_shift = x[: pb.nz, N_DIR], x[pb.nz:, N_DIR]
        sol.sensitivity_s = time.perf_counter() - t1
        return sol

    def theta_column(self, x0, theta0, q, eta, z_prev, p) -> np.ndarray:
        """``dp/dtheta0`` on the differentiated parameters (those of ``q`` and ``x0`` are unit
        vectors: they are copied into ``p``). ``theta0`` also moves the reference
        linearisation, whose derivative is a forward difference of the parameter map itself
        (one implementation of the map). The map is smooth with the track's curvature (< 0.1
        1/m), so the step ``THETA_STEP`` leaves errors near 1e-7 (rounding: 1e-16 * 1e3 m /
        1e-6 m)."""
        cols = self.p_cols
        moved = self.problem.parameters(x0, theta0 + THETA_STEP, q, eta, z_prev)[cols]
        return (moved - p[cols]) / THETA_STEP
