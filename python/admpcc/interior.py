"""Newton's method on the smoothed MPCC ``P_j`` (:mod:`admpcc.sensitivity`): a primal-dual
interior-point method with a fixed barrier ``eps1``, run by the Rust core
(:class:`admpcc._sim.PjNewton`) on the MPCC's compiled CasADi functions (the Jacobian and
Hessian several stages at once: :mod:`admpcc.lanes`) and the stage-wise KKT solve of
:mod:`admpcc.kkt`, so that an iteration costs no Python. Measured on the label at theta
323.8 m of ``admpcc bench label`` (10200-10250 Newton iterations each way): 9.05 s with this
iteration in Python over the same functions and KKT solve, 6.76 s here. Now, by
:attr:`admpcc._sim.PjNewton.work` on the same label: 10767 steps in 1.33 s, of which 0.18 s in
7224 Hessians, 0.27 s in 13223 Jacobians (with ``f`` and its gradient: one per line-search
trial and start) and 0.49 s in the KKT factorisations and solves.

The conditions of ``P_j`` with a slack ``s_i > 0`` and a multiplier ``beta_i > 0`` per
inequality (distance ``d_i(z) = -h_in,i``)::

    grad f + eps2 (z - z_prev) + J_eq' lam - sum_i beta_i grad d_i = 0,   h_eq = 0,
    d(z) - s = 0,   beta_i s_i = mu   (mu = eps1: the paper's eq. 10c)

Eliminating ``ds`` and ``dbeta`` from the linearised system leaves ``K`` of
:mod:`admpcc.kkt` with barrier weights ``beta / s``. Why slacks: the exact penalties of the
soft rows (multipliers up to ``1e4`` in ``f``) put their active rows ``eps1 / 1e4 = 1e-9``
from their bounds. An iteration that keeps ``d(z) > 0`` (the previous version) is cut by the
fraction-to-boundary rule to steps of ``1e-3`` for many iterations from any start that moves
such a row, which is every start of a later Algorithm-1 rollout (its first-order prediction
from another state): there it took 7-10 iterations per stage and failed (IPOPT fallback,
0.3-0.9 s) on several stages per rollout. With slacks the rows may be violated while the
slacks stay positive; iterates with ``d(z) > 0`` take ``s = d(z)``, so from interior starts
(the MPCC's solution) the iteration is the previous one.

Where even that stalls (starts far from the central path: the MPCC's solution at weights far
from its defaults), :meth:`InteriorPoint._newton` with ``mu0`` follows the barrier down from
``mu0`` to ``eps1`` (IPOPT's monotone rule), which gives the active rows room.

It stops on the residual ``r`` of ``P_j`` itself (``beta = eps1 / d(z)``, strictly interior):
``|r|_inf <= tol`` or, when no longer converging, at the rounding level of ``r`` (at least ``1e-5``),
where active rows ``1e-9`` from their bounds leave ``r`` known only to ``1e-5``-``1e-3``.
"""

from __future__ import annotations

from . import _sim

PUSH = 1e-9  # relative distance to a bound under which a start is moved inside
RESTORE = 1e-3  # relative: the largest distance to a bound that a start restores (InteriorPoint._newton)
WIDEN = 1e-2  # relative distance a continuation's start may move a slack (InteriorPoint._newton)
NewtonFailure = _sim.NewtonFailure  # Newton's method on P_j did not converge (or found no interior start)


class InteriorPoint:
    """The Newton iteration of :class:`admpcc.sensitivity.SmoothedMPCC`, which provides the
    structure: ``eps1, eps2``, size ``nz``, inequality rows of ``g`` (``_rows``) and bounded
    variables (``_xb``) with the signs ``_sign`` and bounds ``_bound`` of their distances and
    the scales ``_scale``, the equality rows ``_eq`` and right-hand sides ``_eq_rhs``, the row
    and column of each nonzero of the Jacobian (``_jrow``, ``_jcol``) and the KKT matrix
    ``kkt``."""

    def _build_newton(self, library: str | None) -> None:
        if library is None:
            raise ValueError("P_j needs the MPCC's compiled functions (MPCCConfig(compiled=True))")
        structure = {"nz": self.nz, "eq": self._eq, "eq_rhs": self._eq_rhs, "rows": self._rows,
                     "xb": self._xb, "sign": self._sign, "bound": self._bound, "floor": PUSH * self._scale,
                     "restore": RESTORE * self._scale, "slack": self._slack, "widen": WIDEN * self._scale,
                     "jrow": self._jrow, "jcol": self._jcol, "eps1": self.eps1, "eps2": self.eps2}
        self._ip = _sim.PjNewton(library, structure, self.kkt.rust)

    def _newton(self, z, lam, p, zc, tol: float, max_iter: int, beta=None, dual=None, mu0=None) -> dict:
        """Newton's method on ``P_j`` from ``(z, lam)``: a dict of ``z, lam, iterations`` and,
        at the solution, the residual's ``inf`` and rounding level ``noise``, the multipliers
        on ``g`` (``on_g``), the Jacobian's nonzeros ``jnz`` and the distances ``d``.

        Start: ``z`` moved strictly inside. Without ``beta``, each inequality closer than
        ``PUSH`` (relative) goes to that distance; with the barrier multipliers ``beta`` of the
        ``P_j`` solution ``z`` came from, each one closer than half its distance there
        (``eps1 / beta``, at most ``RESTORE``, relative) goes back to it: variables by clipping,
        rows of ``g`` by raising their slack (a variable bounded below only that enters no
        equality row; parameter changes move the rows, not the slacks). Why the cap: a row far
        from its bound at that solution is inactive, and its predicted distance is as good a
        start as any; restoring it (an edge row 5 m off, predicted 3 m off) raised an
        exact-penalty slack by metres, which the iteration then had to undo (on the 4 states of
        ``admpcc bench label``: 7 % fewer Newton iterations with the cap). Then ``s = max(d(z),
        PUSH)`` and ``beta`` from it, or at least the solver's ``dual``, or ``mu / s``;
        a continuation (``mu0``) first moves each slack
        ``s < mu / beta`` out to ``mu / beta`` where that is less than ``WIDEN`` (relative),
        so that the rows its start holds by large multipliers begin on its central path (else
        ``beta = mu / s`` put them 100 times above their multipliers). Step: ``K`` with
        weights ``beta / s`` and the Hessian at the primal multipliers ``mu / s`` (at
        ``beta`` it failed from MPCC starts that the iteration without slacks solved), with
        IPOPT's inertia correction: where ``K`` lacks the inertia of a minimum (a stage's
        reduced input Hessian is not positive definite, :mod:`admpcc.kkt`) the Hessian is
        shifted by ``delta I`` (first ``1e-4``, else a third of the last shift; raised 100
        times, later 8 times, until it has), so the step descends where the tyre and
        look-ahead rows make the problem nonconvex instead of heading for a saddle. On the 4
        states of ``admpcc bench label``: 3.76 s per label against 5.49 s without both (run
        side by side), rollouts re-centred 1 against 16, fallbacks 0 against 6. Then
        fraction-to-boundary (0.999) on ``s``
        (primal) and ``beta`` (dual, not backtracked); backtracking until the residual norm or
        the merit ``f - mu sum log s + nu (|h_eq|_1 + |d - s|_1)`` decreases enough (Armijo);
        then ``s`` is reset to ``d(z)`` where positive and ``beta`` kept within ``1e10`` of
        ``mu / s`` (IPOPT's kappa_Sigma; 1e6: 10 % more iterations). ``mu0``: barrier
        continuation from ``mu0`` to ``eps1``, divided by 10 whenever the residual of its
        problem is below ``10 mu``; above ``eps1`` the Hessian is evaluated every third step
        only (the steps there only follow the central path: at 3 states of ``admpcc bench
        label``, 3.73 s per label against 4.03-4.05 s, the same iterations and ``l``). Stops at ``|r|_inf <= tol``, or when no longer converging
        at the rounding level of ``r``: the distance ``d = b - g`` of a row is known to
        ``eps_mach (|g| + |b|)``, so its barrier term ``eps1 / d`` to ``eps1 eps_mach (|g| +
        |b|) / d^2``; an edge row held by its exact penalty (``d = 1e-9`` m) is known to 1e-3
        (the estimate allows 100 roundings, at least 1e-5). Raises ``NewtonFailure``, or
        ``SingularKKT`` where ``K`` is singular.
        """
        return self._ip.solve(z, lam, p, zc, tol, max_iter, beta, dual, mu0)
