"""Sensitivities of the MPCC policy through the smoothed problem ``P_j`` (paper eqs. 9-11, SPEC §5).

Notation (the paper's): ``z`` the MPCC's NLP variables (states, inputs, progress ``theta``,
progress rates ``v`` and the slacks of the soft rows), ``p`` its parameters
(:meth:`admpcc.mpcc.MPCC.parameters`), ``h_eq(z; p) = 0`` its equality rows (rows of ``g`` with
``lbg == ubg``: ``x_0``, ``theta_0`` and the dynamics) and ``h_in(z; p) < 0`` one row per finite
inequality bound of ``g`` and of ``z``. The smoothed problem is built from the MPCC's own NLP, so
it is the same problem::

    P_j:  min_z  f(z; p) - eps1 sum_i log(-h_in,i(z; p)) + eps2/2 ||z - z_prev||^2
          s.t.   h_eq(z; p) = 0

with ``z_prev`` the solution of ``P_{j-1}`` (or the MPCC's). Its optimality conditions are
``r(w; p) = [grad_z L; h_eq] = 0`` for ``w = (z, lambda)`` and ``L`` the barrier objective plus
``lambda' h_eq``. This is the paper's eq. 10 with ``beta`` eliminated: eq. 10c gives
``beta_i = -eps1 / h_in,i > 0`` (so 10d holds) and the barrier's gradient is
``sum_i beta_i grad h_in,i``, the ``beta`` term of 10a; eliminating the linearised 10c,
``d beta_i = beta_i / (-h_in,i) d h_in,i``, from the linearised eq. 10 leaves ``K = dr/dw``, so
``dw/dp = -K^-1 dr/dp`` (implicit function theorem) is the ``dz/dp`` of eq. 11. With
``H = hess f + sum_k lambda_k hess h_eq,k + sum_i beta_i hess h_in,i`` (the solver's own
``nlp_hess_l`` with multipliers ``(lambda, beta)`` on ``g``; the bounds on ``z`` are linear)::

    K = [[H + sum_i beta_i/(-h_in,i) grad h_in,i grad h_in,i' + eps2 I,  J_eq'],
         [J_eq,                                                           0   ]]

so ``K`` reuses the MPCC's compiled derivative code; only ``dr/dp`` is built here (a small SX
Function: ``eta``, the expensive part of the dynamics, is not differentiated).

Solve: Newton's method on the primal-dual conditions with slacks (:mod:`admpcc.interior`)
from a warm start moved inside (:meth:`InteriorPoint._newton`); where it fails, the same with
a barrier continuation from ``MU0``, then (the fallback) from ``MU_FAR`` (tyre and look-ahead
curvature make the MPCC nonconvex along late steering inputs). It stops at ``|r|_inf <= tol``
or at the rounding level of ``r``. The fallback was IPOPT on ``P_j`` (from the same start, in
CasADi's virtual machine): on the 10 stages of the 4 states of ``admpcc bench label`` that
reached it, IPOPT solved 6 in 0.12-0.39 s each and failed on 4 after 0.42-0.51 s; the
continuation from ``MU_FAR`` solves 8 of them (2 of IPOPT's failures among them) in
0.01-0.07 s and fails on the other 2 after 0.09-0.10 s, so IPOPT was removed.

Linear algebra (fixed sparsity pattern, stage-wise Riccati solve, Remark 1's check of a
singular or ill-conditioned ``K``, which raises :class:`SingularKKT`): :mod:`admpcc.kkt`.

Smoothing parameters, in units of the MPCC's scaled cost ``f`` (``cost_scale`` brings it near 1
per stage): ``eps1 = 1e-5`` and ``eps2 = 1e-6``. The tightest box the barrier distorts is the
steering rate's (``|ddelta| <= 0.4``, weight ``r_ddelta = 10``, curvature ``2e-2`` in ``f``):
at its centre the barrier adds ``2 eps1 / 0.4^2 = 1.25e-4``, 0.6 % of that curvature (``1e-3``
would add 60 %); ``eps2`` is 1/2000 of the smallest cost curvature (``q_c``). Smaller values only
sharpen the barrier of active rows (curvature ``beta^2 / eps1``), which Newton pays for.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .interior import InteriorPoint, NewtonFailure
from .kkt import Buffered, KKTMatrix, SingularKKT, csc, entries  # noqa: F401 (SingularKKT: solve's error)

EPS1 = 1e-5
EPS2 = 1e-6
MU0, MU0_ITER = 1e-3, 100  # barrier continuation tried when Newton's method fails (_newton)
MU_FAR, MU_FAR_ITER = 1e-1, 300  # the fallback: a continuation from further up the central path
N_DIR = 11  # parameter directions of the sensitivities: q (3), x0 (7), theta0 (1)
@dataclass
class PjSolution:
    """A solution of ``P_j``: ``z``, equality multipliers ``lam`` and barrier multipliers
    ``beta = eps1 / -h_in`` at parameters ``p``.

    ``dz`` (``len(z) x 11``, ``None`` without sensitivities) holds ``dz/dq``, ``dz/dx0`` and
    ``dz/dtheta0`` in its columns 0-2, 3-9 and 10 (``dlam`` the same for ``lam``); ``theta0``'s
    column includes the reference linearisation's dependence on ``theta0``. ``shift`` (and
    ``lam_shift``): the first-order change of the solution when ``P_j`` is centred at ``z``
    itself (linearisation and proximal centre), the next rollout's problem. ``condition``
    estimates the condition number of the equilibrated ``K`` (``nan`` without sensitivities);
    ``continued`` that the barrier continuation was used (Newton's method at ``eps1`` having
    failed, or skipped), ``fallback`` that the continuation from ``MU_FAR`` solved it, that
    from ``MU0`` having failed;
    ``solve_s`` and ``sensitivity_s`` are the seconds spent in Newton's method and in the IFT;
    ``problem`` keeps what :meth:`SmoothedMPCC.differentiate` needs to add the sensitivities
    later (``solve(..., sensitivities=False)``).
    """

    z: np.ndarray
    lam: np.ndarray
    beta: np.ndarray
    p: np.ndarray
    iterations: int
    residual: float
    fallback: bool = False
    continued: bool = False
    condition: float = np.nan
    dz: np.ndarray | None = None
    dlam: np.ndarray | None = None
    shift: np.ndarray | None = None
    lam_shift: np.ndarray | None = None
    solve_s: float = 0.0
    sensitivity_s: float = 0.0
    problem: tuple | None = None  # x0, theta0, q, eta, z_prev; multipliers on g, jac_g nonzeros, d


class SmoothedMPCC(InteriorPoint):
    """``P_j`` for one :class:`admpcc.mpcc.MPCC`: Newton solve and IFT sensitivities."""

    def __init__(self, mpcc, eps1: float = EPS1, eps2: float = EPS2):
        nlp = mpcc.nlp()
        self.mpcc, self.layout, self.eps1, self.eps2 = mpcc, nlp["layout"], eps1, eps2
        lbg, ubg, lbx, ubx = (np.asarray(nlp[k], dtype=float) for k in ("lbg", "ubg", "lbx", "ubx"))
        eq = lbg == ubg
        self._eq, self._eq_rhs = np.flatnonzero(eq), lbg[eq]
        self._up, self._lo = np.flatnonzero(~eq & np.isfinite(ubg)), np.flatnonzero(~eq & np.isfinite(lbg))
        self._xl, self._xu = np.flatnonzero(np.isfinite(lbx)), np.flatnonzero(np.isfinite(ubx))
        # Every inequality, in the order of the distances d = -h_in: upper rows of g, lower rows,
        # lower bounds of z, upper bounds; sign of d's dependence on g or z and the bound.
        self._rows = np.concatenate([self._up, self._lo])
        self._xb = np.concatenate([self._xl, self._xu])
        self._sign = np.concatenate([-np.ones(self._up.size), np.ones(self._lo.size),
                                     np.ones(self._xl.size), -np.ones(self._xu.size)])
        self._bound = np.concatenate([ubg[self._up], lbg[self._lo], lbx[self._xl], ubx[self._xu]])
        self._scale = np.maximum(1.0, np.abs(self._bound))
        self.nz, self.neq, self.n_in = lbx.size, self._eq.size, self._rows.size
        jac_sp, hess = nlp["nlp_jac_g"].sparsity_out(1), nlp["nlp_hess_l"]
        self.kkt = KKTMatrix(jac_sp, hess.sparsity_out(hess.n_out() - 1), self._eq, self._rows,
                             self._xb, eps2, self.layout["stages"])
        self.ng = jac_sp.size1()
        self._slacks(jac_sp, lbx, ubx)
        self._shift_maps()
        self._build_newton(nlp["library"])
        self._build_symbolic(nlp, (lbg, ubg, lbx, ubx))

    # -- structure ----------------------------------------------------------------------------
    def _slacks(self, jac_sp, lbx, ubx) -> None:
        """The slack of each inequality row (the nonzero of ``g``'s Jacobian where it enters the
        row): a variable of it bounded below only that enters no equality row (raising it moves
        nothing else); -1 if none."""
        jrow, self._jcol = entries(jac_sp)
        self._jrow = jrow
        free = np.ones(self.nz, dtype=bool)
        free[self._jcol[self.kkt.jeq]] = False
        slack_like = np.isfinite(lbx[self._jcol]) & ~np.isfinite(ubx[self._jcol]) & free[self._jcol]
        self._slack = np.array([next(iter(np.flatnonzero((jrow == row) & slack_like)), -1)
                                for row in self._rows], dtype=int)

    def _shift_maps(self) -> None:
        """For :meth:`shifted`: the index, one period earlier, of every variable, equality
        multiplier and inequality whose stage ``i`` takes stage ``i + 1``'s value where that slot
        means the same (the stage state always, inputs and path rows between two middle stages,
        the dynamics rows); the others keep their own."""
        st = self.layout["stages"]
        off, rows, nx = st["offsets"], st["rows"], st["nx"]
        n = off.size - 2  # stages 0..n, n the terminal one
        var = np.arange(self.nz)
        for i in range(n):
            width = nx if i == n - 1 else off[i + 1] - off[i]
            var[off[i]:off[i] + width] = off[i + 1] + np.arange(width)
        row = np.arange(self.ng)
        for i in range(n - 1):
            r = np.setdiff1d(np.arange(rows[i], rows[i + 1]), st["initial"])
            row[r] = rows[i + 1] + r - rows[i]
        n_in = self._rows.size
        keys = [("g", r, sg) for r, sg in zip(self._rows, self._sign[:n_in])]
        keys += [("z", v, sg) for v, sg in zip(self._xb, self._sign[n_in:])]
        where = {k: i for i, k in enumerate(keys)}
        self._shift_z = var
        self._shift_in = np.array([where.get((kind, (row if kind == "g" else var)[j], sg), k)
                                   for k, (kind, j, sg) in enumerate(keys)])
        eq = {r: i for i, r in enumerate(self._eq)}
        self._shift_eq = np.array([eq.get(row[r], i) for i, r in enumerate(self._eq)])
        self._terminal = (off[n] + np.arange(nx), off[n - 1] + np.arange(nx))

    def shifted(self, sol: "PjSolution") -> dict:
        """``sol`` one control period later, as :meth:`solve`'s ``start``, ``lam`` and ``beta``:
        stage ``i`` takes stage ``i + 1``'s variables and multipliers, the last stage state is
        extrapolated linearly, the rest keeps its values (:meth:`_shift_maps`)."""
        z = sol.z[self._shift_z]
        last, before = self._terminal
        z[last] = 2 * sol.z[last] - sol.z[before]
        return {"start": z, "lam": sol.lam[self._shift_eq], "beta": sol.beta[self._shift_in]}

    def _build_symbolic(self, nlp: dict, bounds) -> None:
        """``dr/dp`` of ``P_j`` in CasADi SX, for every parameter but ``eta`` (held fixed, it enters
        only the dynamics)."""
        lbg, ubg, lbx, ubx = bounds
        z, lam = ca.SX.sym("z", self.nz), ca.SX.sym("lam", self.neq)
        p, zc = ca.SX.sym("p", nlp["p"].numel()), ca.SX.sym("zc", self.nz)
        f, g = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]]).expand()(z, p)
        h_in = ca.vertcat(g[self._up.tolist()] - ubg[self._up], lbg[self._lo] - g[self._lo.tolist()],
                          lbx[self._xl] - z[self._xl.tolist()], z[self._xu.tolist()] - ubx[self._xu])
        h_eq = g[self._eq.tolist()] - self._eq_rhs
        f_bar = f - self.eps1 * ca.sum1(ca.log(-h_in)) + self.eps2 / 2 * ca.sumsqr(z - zc)
        r = ca.vertcat(ca.gradient(f_bar + ca.dot(lam, h_eq), z), h_eq)
        self._p_cols = np.setdiff1d(np.arange(p.numel()), self.layout["p_eta"])
        full = np.zeros((p.numel(), N_DIR))  # the columns of q and x0 in _tangent
        full[self.layout["p_q"], np.arange(3)] = 1.0
        full[self.layout["p_x0"], 3 + np.arange(7)] = 1.0
        self._tangent_qx0 = full[self._p_cols]
        fn = ca.Function("kkt_p", [z, lam, p, zc], [ca.jacobian(r, p[self._p_cols.tolist()])])
        self._rp, self._rp_matrix = Buffered(fn), csc(fn.sparsity_out(0))

    # -- the smoothed policy and its sensitivities ---------------------------------------------
    def multipliers(self, lam_x: np.ndarray, lam_g: np.ndarray):
        """The solver's multipliers (CasADi's signs) as ``(lam, dual)`` for :meth:`solve`."""
        on_g = np.concatenate([lam_g[self._rows], lam_x[self._xb]])
        return lam_g[self._eq], np.maximum(-self._sign * on_g, 0.0)

    def solve(self, x0, theta0: float, q, eta, z_prev: np.ndarray, *, start=None, lam=None,
              beta=None, dual=None, tol: float = 1e-8, max_iter: int = 40,
              sensitivities: bool = True, fallback: bool = True, continuation: bool = False) -> PjSolution:
        """Solve ``P_j`` at ``(x0, theta0, q, eta)`` with proximal centre ``z_prev``.

        The reference is linearised along ``z_prev`` (as :meth:`MPCC.solve` does along its warm
        start). Newton starts from ``start`` (default ``z_prev``) with its progress moved to
        ``theta0`` and its stage-0 state set to ``x0``, from the equality multipliers ``lam``
        (default zero), and either the barrier multipliers ``beta`` of the ``P_j`` solution the
        start comes from (its distances to the bounds are restored, up to a cap:
        :meth:`InteriorPoint._newton`) or the
        solver's ``dual`` multipliers of the MPCC solution it is (:meth:`multipliers`), which
        start the primal-dual iteration. ``tol`` bounds ``|r|_inf``; if Newton's method fails
        (or at once with ``continuation``), the continuation from ``MU0``, then (unless
        ``fallback`` is False: then the ``NewtonFailure`` is raised) that from ``MU_FAR`` solve
        ``P_j`` from the same start; the result's ``continued`` and ``fallback`` tell which
        did). With ``sensitivities`` the
        result carries ``dz/dq``, ``dz/dx0`` and ``dz/dtheta0`` by the implicit function
        theorem (else :meth:`differentiate` adds them later).
        """
        t0 = time.perf_counter()
        z_prev = np.asarray(z_prev, dtype=float)
        p = self.mpcc.parameters(x0, theta0, q, eta, z_prev)
        lay = self.layout
        z = np.array(z_prev if start is None else start, dtype=float)
        z[lay["x_theta"]] += theta0 - z[lay["x_theta"][0]]
        z[lay["x_state0"]] = x0
        lam = np.zeros(self.neq) if lam is None else np.asarray(lam, dtype=float)
        far, continued = False, continuation
        if not continuation:
            try:
                res = self._newton(z, lam, p, z_prev, tol, max_iter, beta, dual)
            except NewtonFailure:
                continued = True
        if continued:
            try:
                res = self._newton(z, lam, p, z_prev, tol, MU0_ITER, beta, dual, MU0)
            except NewtonFailure:
                if not fallback:
                    raise
                res = self._newton(z, lam, p, z_prev, tol, MU_FAR_ITER, beta, dual, MU_FAR)
                far = True
        sol = PjSolution(z=res["z"], lam=res["lam"], beta=self.eps1 / res["d"], p=p,
                         iterations=res["iterations"], residual=res["inf"], fallback=far,
                         continued=continued,
                         problem=(np.array(x0, dtype=float), float(theta0), np.array(q, dtype=float),
                                  np.array(eta, dtype=float), z_prev, res["on_g"], res["jnz"], res["d"]))
        sol.solve_s = time.perf_counter() - t0
        if sensitivities:
            self.differentiate(sol)
        return sol

    def differentiate(self, sol: PjSolution) -> PjSolution:
        """``sol`` with its sensitivities (``dz``, ``dlam``, ``shift``, ``lam_shift``,
        ``condition``; see :class:`PjSolution`) by the implicit function theorem; raises
        :class:`SingularKKT` where ``K`` is singular or ill-conditioned (Remark 1)."""
        t1 = time.perf_counter()
        x0, theta0, q, eta, z_prev, on_g, jnz, d = sol.problem
        z, p = sol.z, sol.p
        self._rp_matrix.data[:] = self._rp(z, sol.lam, p, z_prev)[0]
        dr = self._rp_matrix @ self._tangent(x0, theta0, q, eta, z_prev, p)
        # Re-centred at z: the linearisation moves along z, the proximal term's centre to z.
        moved = self.mpcc.parameters(x0, theta0, q, eta, z)[self._p_cols] - p[self._p_cols]
        shift = self._rp_matrix @ moved - np.concatenate([self.eps2 * (z - z_prev), np.zeros(self.neq)])
        rhs = np.column_stack([dr, shift, self.kkt.probe])
        x, condition, err = self._ip.sensitivities(z, p, on_g, jnz, d, rhs)
        sol.condition = self.kkt.trust(x, condition, err)
        sol.dz, sol.dlam = -x[: self.nz, :N_DIR], -x[self.nz:, :N_DIR]
        sol.shift, sol.lam_shift = -x[: self.nz, N_DIR], -x[self.nz:, N_DIR]
        sol.sensitivity_s = time.perf_counter() - t1
        return sol

    def _tangent(self, x0, theta0, q, eta, z_prev, p) -> np.ndarray:
        """``dp/d(q, x0, theta0)`` on the differentiated parameters. ``q`` and ``x0`` are copied
        into ``p``; ``theta0`` also moves the reference linearisation, whose derivative is a
        forward difference of ``MPCC.parameters`` itself (one implementation of the map). The
        map is smooth with the track's curvature (< 0.1 1/m), so the step ``1e-6`` m leaves
        errors near 1e-7 (rounding: 1e-16 * 1e3 m / 1e-6 m)."""
        h, cols = 1e-6, self._p_cols
        out = self._tangent_qx0.copy()
        out[:, 10] = (self.mpcc.parameters(x0, theta0 + h, q, eta, z_prev)[cols] - p[cols]) / h
        return out
