"""Newton's method on the smoothed problem ``P_j``: a primal-dual interior-point iteration at a
fixed barrier ``eps1``, run by the Rust core (:class:`admpcc._sim.PjNewton`) on the NLP's compiled
CasADi library and the stage-wise KKT solve of :mod:`admpcc.smoothed.kkt`, so that an iteration
costs no Python. Its rules (start, continuation, step with IPOPT's inertia correction, line
search, stop at ``|r|_inf <= tol`` or at the residual's rounding level) are written once, in the
docs of ``rust/sim/src/interior/mod.rs``.

The conditions of ``P_j`` with a slack ``s_i > 0`` and a multiplier ``beta_i > 0`` per
inequality (distance ``d_i(z) = -h_in,i``)::

    grad f + eps2 (z - z_prev) + J_eq' lam - sum_i beta_i grad d_i = 0,   h_eq = 0,
    d(z) - s = 0,   beta_i s_i = mu   (mu = eps1: the paper's eq. 10c)

Why slacks: the exact penalties of the soft rows put their active rows about ``1e-9`` from their
bounds, and an iteration that keeps ``d(z) > 0`` is cut by the fraction-to-boundary rule to tiny
steps from any start that moves such a row, which is every start of a later Algorithm-1 rollout
(a first-order prediction from another state). With slacks the rows may be violated while the
slacks stay positive.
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
