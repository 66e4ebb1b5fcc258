"""Newton's method on the smoothed problem ``P_j``: a primal-dual interior-point iteration at a
fixed barrier ``eps1``, run by the Rust core (:class:`admpcc._sim.PjNewton`,
``rust/sim/src/interior/``) on the NLP's compiled CasADi library and the stage-wise KKT solve
of :mod:`admpcc.smoothed.kkt`, so that an iteration costs no Python.

The conditions of ``P_j`` with a slack ``s_i > 0`` and a multiplier ``beta_i > 0`` per
inequality (distance ``d_i(z) = -h_in,i``)::

    grad f + eps2 (z - z_prev) + J_eq' lam - sum_i beta_i grad d_i = 0,   h_eq = 0,
    d(z) - s = 0,   beta_i s_i = mu   (mu = eps1: the paper's eq. 10c)

Eliminating ``ds`` and ``dbeta`` from the linearised system leaves ``K`` with barrier weights
``beta / s``. Why slacks: the exact penalties of the soft rows put their active rows about
``1e-9`` from their bounds; an iteration that keeps ``d(z) > 0`` is cut by the
fraction-to-boundary rule to tiny steps from any start that moves such a row, which is every
start of a later Algorithm-1 rollout (a first-order prediction from another state). With
slacks the rows may be violated while the slacks stay positive; iterates with ``d(z) > 0``
take ``s = d(z)``.

Start: ``z`` moved strictly inside. Without ``beta``, each inequality closer than ``PUSH``
(relative) goes to that distance; with the barrier multipliers ``beta`` of the ``P_j`` solution
the start came from, each one closer than half its distance there (``eps1 / beta``, at most
``RESTORE`` relative) goes back to it, variables by clipping and rows of ``g`` by raising their
slack variable. The cap: a row far from its bound at that solution is inactive, and restoring
it would move an exact-penalty slack by metres that the iteration must then undo.

Step: ``K`` with weights ``beta / s`` and the Hessian at the primal multipliers ``mu / s``, with
IPOPT's inertia correction (where a stage's reduced input Hessian is not positive definite the
Hessian is shifted by ``delta I`` until it is), so that the step descends where the tyre and
look-ahead rows make the problem nonconvex; fraction-to-boundary (0.999) on ``s`` and ``beta``;
backtracking on the residual norm or the merit ``f - mu sum log s + nu (|h_eq|_1 + |d - s|_1)``
(Armijo); then ``s = d(z)`` where positive and ``beta`` within ``1e10`` of ``mu / s`` (IPOPT's
kappa_Sigma).

Continuation (``mu0``): where the iteration at ``eps1`` stalls (starts far from the central
path), the barrier is followed down from ``mu0`` to ``eps1``, divided by 10 whenever the
residual of its problem is below ``10 mu``; each slack its start holds by a large multiplier is
first moved out to ``mu / beta`` where that is less than ``WIDEN`` (relative), and above
``eps1`` the Hessian is evaluated every third step only (the steps there only follow the
central path).

It stops at ``|r|_inf <= tol`` of ``P_j``'s own residual (``beta = eps1 / d(z)``), or when no
longer converging at the rounding level of ``r``: the distance ``d = b - g`` of a row is known
to ``eps_mach (|g| + |b|)``, so its barrier term ``eps1 / d`` to ``eps1 eps_mach (|g| + |b|) /
d^2`` (the level allows 100 roundings, and is at least ``1e-5``).
"""

from __future__ import annotations

import numpy as np

from .. import _sim

PUSH = 1e-9
"""Relative distance to a bound under which a start is moved inside."""
RESTORE = 1e-3
"""Relative: the largest distance to a bound that a start restores."""
WIDEN = 1e-2
"""Relative distance by which a continuation's start may move a slack."""

NewtonFailure = _sim.NewtonFailure
"""Newton's method on ``P_j`` did not converge (or found no interior start)."""


class Newton:
    """The iteration for one problem structure: ``library`` the NLP's compiled library,
    ``structure`` its rows (keys of :class:`admpcc._sim.PjNewton`'s ``structure`` but the
    three thresholds, which are derived here from ``scale``), ``kkt`` the Rust core's ``K``."""

    def __init__(self, library: str | None, structure: dict, scale: np.ndarray, kkt):
        if library is None:
            raise ValueError("P_j needs the MPCC's compiled functions (MPCCConfig(compiled=True))")
        self.core = _sim.PjNewton(library, {**structure, "floor": PUSH * scale,
                                            "restore": RESTORE * scale, "widen": WIDEN * scale}, kkt)

    def solve(self, z, lam, p, zc, tol: float, max_iter: int, beta=None, dual=None, mu0=None) -> dict:
        """Newton's method on ``P_j`` centred at ``zc`` from ``(z, lam)`` (module docstring):
        a dict of ``z, lam, iterations`` and, at the solution, the residual's ``inf`` and
        rounding level ``noise``, the multipliers on ``g`` (``on_g``), the Jacobian's nonzeros
        ``jnz`` and the distances ``d``. ``beta``: the barrier multipliers of the solution the
        start came from (its distances are restored); ``dual``: a solver's multipliers (a floor
        for the start's); ``mu0``: the continuation's first barrier. Raises
        :data:`NewtonFailure`, or :class:`admpcc.smoothed.SingularKKT` where ``K`` is singular."""
        return self.core.solve(z, lam, p, zc, tol, max_iter, beta, dual, mu0)

    def sensitivities(self, z, p, on_g, jnz, d, rhs):
        """``K^-1 rhs`` at a solution, with Remark 1's condition estimate and residual."""
        return self.core.sensitivities(z, p, on_g, jnz, d, rhs)

    @property
    def work(self):
        """What the iterations spent so far (:attr:`admpcc._sim.PjNewton.work`)."""
        return self.core.work
