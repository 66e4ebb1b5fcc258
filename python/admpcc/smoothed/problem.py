"""The smoothed problem ``P_j`` of an NLP (paper eqs. 9-11, SPEC §5), and its MPCC adapter.

Notation (the paper's): ``z`` the MPCC's NLP variables (states, inputs, progress ``theta``,
progress rates ``v`` and the slacks of the soft rows), ``p`` its parameters
(:meth:`admpcc.mpcc.MPCC.parameters`), ``h_eq(z; p) = 0`` its equality rows (rows of ``g`` with
``lbg == ubg``: ``x_0``, ``theta_0`` and the dynamics) and ``h_in(z; p) < 0`` one row per finite
inequality bound of ``g`` and of ``z``. :class:`SmoothedProblem` takes a bare NLP (its
expressions, bounds, compiled library and layout) and the map from ``(x0, theta0, q, eta)`` and
a linearisation point to ``p``; :class:`SmoothedMPCC` connects it to an
:class:`admpcc.mpcc.MPCC`, so that it smooths exactly the MPCC's problem::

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

so ``K`` reuses the NLP's compiled derivative code; ``dr/dp`` and the IFT are
:mod:`admpcc.smoothed.sensitivities`.

Solve: Newton's method on the primal-dual conditions with slacks
(:mod:`admpcc.smoothed.newton`) from a warm start moved inside; where it fails, the same with a
barrier continuation from ``MU0``, then (the fallback) from ``MU_FAR`` (tyre and look-ahead
curvature make the MPCC nonconvex along late steering inputs). It stops at ``|r|_inf <= tol``
or at the rounding level of ``r``.

Linear algebra (fixed sparsity pattern, stage-wise Riccati solve, Remark 1's check of a
singular or ill-conditioned ``K``, which raises :class:`SingularKKT`): :mod:`admpcc.smoothed.kkt`.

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

import numpy as np

from .kkt import KKTMatrix
from .newton import Newton, NewtonFailure
from .sensitivities import IFT
from .sparsity import entries

EPS1 = 1e-5
EPS2 = 1e-6
MU0, MU0_ITER = 1e-3, 100  # barrier continuation tried when Newton's method fails (_newton)
MU_FAR, MU_FAR_ITER = 1e-1, 300  # the fallback: a continuation from further up the central path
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


class SmoothedProblem:
    """``P_j`` of a bare NLP: Newton solve with continuation and IFT sensitivities.

    ``nlp``: the NLP as :meth:`admpcc.mpcc.MPCC.nlp` gives it (expressions ``x, p, f, g``, bounds,
    the solver's derivative Functions, the compiled ``library`` and the ``layout``);
    ``parameters(x0, theta0, q, eta, z)``: the parameter vector ``p`` with the reference
    linearised along ``z``; ``eps1``, ``eps2``: the barrier and proximal weights.
    """

    def __init__(self, nlp: dict, parameters, eps1: float = EPS1, eps2: float = EPS2):
        self.parameters, self.layout, self.eps1, self.eps2 = parameters, nlp["layout"], eps1, eps2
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
        structure = {"nz": self.nz, "eq": self._eq, "eq_rhs": self._eq_rhs, "rows": self._rows,
                     "xb": self._xb, "sign": self._sign, "bound": self._bound, "slack": self._slack,
                     "jrow": self._jrow, "jcol": self._jcol, "eps1": eps1, "eps2": eps2}
        self.newton = Newton(nlp["library"], structure, self._scale, self.kkt.rust)
        self.ift = IFT(self, nlp, (lbg, ubg, lbx, ubx))

    @property
    def inequalities(self):
        """The inequalities by kind: rows of ``g`` bounded above and below, variables bounded
        below and above (the order of the distances ``d``)."""
        return self._up, self._lo, self._xl, self._xu

    @property
    def eq_rows(self) -> np.ndarray:
        """The equality rows of ``g``."""
        return self._eq

    @property
    def eq_rhs(self) -> np.ndarray:
        """Their right-hand sides."""
        return self._eq_rhs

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

    # -- the smoothed policy and its sensitivities ---------------------------------------------
    def multipliers(self, lam_x: np.ndarray, lam_g: np.ndarray):
        """The solver's multipliers (CasADi's signs) as ``(lam, dual)`` for :meth:`solve`."""
        on_g = np.concatenate([lam_g[self._rows], lam_x[self._xb]])
        return lam_g[self._eq], np.maximum(-self._sign * on_g, 0.0)

    def solve(self, x0, theta0: float, q, eta, z_prev: np.ndarray, *, start=None, lam=None,
              beta=None, dual=None, tol: float = 1e-8, max_iter: int = 40,
              sensitivities: bool = True, fallback: bool = True, continuation: bool = False,
              mu0: float = MU0) -> PjSolution:
        """Solve ``P_j`` at ``(x0, theta0, q, eta)`` with proximal centre ``z_prev``.

        The reference is linearised along ``z_prev`` (as :meth:`MPCC.solve` does along its warm
        start). Newton starts from ``start`` (default ``z_prev``) with its progress moved to
        ``theta0`` and its stage-0 state set to ``x0``, from the equality multipliers ``lam``
        (default zero), and either the barrier multipliers ``beta`` of the ``P_j`` solution the
        start comes from (its distances to the bounds are restored, up to a cap:
        :mod:`admpcc.smoothed.newton`) or the
        solver's ``dual`` multipliers of the MPCC solution it is (:meth:`multipliers`), which
        start the primal-dual iteration. ``tol`` bounds ``|r|_inf``; if Newton's method fails
        (or at once with ``continuation``), the continuation from ``mu0``, then (unless
        ``fallback`` is False: then the ``NewtonFailure`` is raised) that from ``MU_FAR`` solve
        ``P_j`` from the same start; the result's ``continued`` and ``fallback`` tell which
        did). With ``sensitivities`` the
        result carries ``dz/dq``, ``dz/dx0`` and ``dz/dtheta0`` by the implicit function
        theorem (else :meth:`differentiate` adds them later).
        """
        t0 = time.perf_counter()
        z_prev = np.asarray(z_prev, dtype=float)
        p = self.parameters(x0, theta0, q, eta, z_prev)
        lay = self.layout
        z = np.array(z_prev if start is None else start, dtype=float)
        z[lay["x_theta"]] += theta0 - z[lay["x_theta"][0]]
        z[lay["x_state0"]] = x0
        lam = np.zeros(self.neq) if lam is None else np.asarray(lam, dtype=float)
        far, continued = False, continuation
        if not continuation:
            try:
                res = self.newton.solve(z, lam, p, z_prev, tol, max_iter, beta, dual)
            except NewtonFailure:
                continued = True
        if continued:
            try:
                res = self.newton.solve(z, lam, p, z_prev, tol, MU0_ITER, beta, dual, mu0)
            except NewtonFailure:
                if not fallback:
                    raise
                res = self.newton.solve(z, lam, p, z_prev, tol, MU_FAR_ITER, beta, dual, MU_FAR)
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
        return self.ift.differentiate(sol)


class SmoothedMPCC(SmoothedProblem):
    """``P_j`` of one :class:`admpcc.mpcc.MPCC`: its NLP, and its parameter map with the
    reference linearised along the proximal centre (as the MPCC linearises along its warm
    start)."""

    def __init__(self, mpcc, eps1: float = EPS1, eps2: float = EPS2):
        self.mpcc = mpcc
        super().__init__(mpcc.nlp(), mpcc.parameters, eps1, eps2)
