"""Algorithm 1 of the paper: the MPCC's weights ``q`` tuned on its own closed loop.

Projected gradient in ``log q`` on the box ``Q = [Q_LOW, Q_HIGH]``:
``q <- Proj_Q(q exp(-gamma s / |s|_inf))`` with ``s = q * dl/dq``, so ``gamma`` bounds the
relative change of every weight (a trust factor, at most ``GAMMA0``; it starts at ``GAMMA0 /
3``, a cautious first step that keeps the next rollout's warm starts close). Each rollout
evaluates the previous step's candidate; if ``l`` did not decrease (or a solve failed) the
candidate is rejected, the previous ``q`` and its centres are kept and ``gamma`` halves, else
``gamma`` grows by 1.5; the accepted ``l`` is monotone. ``n_iter`` rollouts in all (``H`` policy
evaluations each). A candidate is rolled out without sensitivities; only an accepted one that
another step follows is differentiated (:meth:`admpcc.diff.DiffMPCC.differentiate`), which
spares the IFT solves of rejected candidates and of the last rollout.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..defaults import ITERS, Q0, Q_HIGH, Q_LOW, H
from ..smoothed import NewtonFailure, SingularKKT

GAMMA0 = 0.3
"""Largest change of ``log q`` per iteration (a factor of 1.35)."""


@dataclass
class Optimization:
    """Algorithm 1's trace: per rollout the ``q`` evaluated, its ``l`` (``inf``: a solve failed)
    and whether it was accepted; ``q``, ``loss`` the best; times of solves and sensitivities,
    Newton iterations, fallbacks and re-centred rollouts of the rollouts that finished."""

    q: np.ndarray
    loss: float
    q_iter: list = field(default_factory=list)
    loss_iter: list = field(default_factory=list)
    accepted: list = field(default_factory=list)
    solve_s: float = 0.0
    sensitivity_s: float = 0.0
    seconds: float = 0.0
    newton_iterations: int = 0
    fallbacks: int = 0
    recentred: int = 0

    def add(self, rollout) -> None:
        """Count a finished :class:`admpcc.diff.Rollout`'s work."""
        self.solve_s += rollout.solve_s
        self.sensitivity_s += rollout.sensitivity_s
        self.newton_iterations += rollout.newton_iterations
        self.fallbacks += rollout.fallbacks
        self.recentred += rollout.recentred is not None


def optimize(diff, x0, theta0: float, eta, q0=Q0, H: int = H, n_iter: int = ITERS,
             gamma0: float = GAMMA0, tol: float = 1e-6) -> Optimization:
    """Algorithm 1 for the :class:`admpcc.diff.DiffMPCC` ``diff`` from ``q0`` with ``n_iter``
    closed-loop rollouts of ``H`` steps from ``(x0, theta0)`` under ``eta`` (module docstring)."""
    started = time.perf_counter()
    q = np.clip(np.asarray(q0, dtype=float), Q_LOW, Q_HIGH)
    best = diff.rollout(x0, theta0, eta, q, H, tol=tol)
    out = Optimization(q=q, loss=best.loss, q_iter=[q], loss_iter=[best.loss], accepted=[True])
    out.add(best)
    gamma = gamma0 / 3
    for k in range(n_iter - 1):
        s = best.q * best.grad
        if not np.any(s):
            break
        cand = np.clip(best.q * np.exp(-gamma * s / np.max(np.abs(s))), Q_LOW, Q_HIGH)
        try:
            trial = diff.rollout(x0, theta0, eta, cand, H, centres=best.solutions, predict=best,
                                 tol=tol, recentre=True, gradient=False)
            ok = trial.loss < best.loss
            if ok and k < n_iter - 2:  # only an accepted candidate's gradient is used
                diff.differentiate(trial)
        except (NewtonFailure, SingularKKT):
            trial, ok = None, False
        out.q_iter.append(cand), out.accepted.append(ok)
        out.loss_iter.append(np.inf if trial is None else trial.loss)
        if trial is not None:
            out.add(trial)
        if ok:
            best, gamma = trial, min(gamma0, 1.5 * gamma)
        else:
            gamma /= 2
    out.q, out.loss, out.seconds = best.q, best.loss, time.perf_counter() - started
    return out
