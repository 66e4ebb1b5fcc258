"""The Diff-MPCC's closed loop and its total derivative in ``q`` (paper eqs. 6-8, SPEC §5).

Notation (the paper's): ``H`` the long horizon, ``x̄_i, θ̄_i`` the closed loop's states and
progress, ``(ū_i, v̄_i) = π̄(x̄_i, θ̄_i; q, eta)`` the first input and progress rate of the smoothed
MPCC ``P_j`` (:mod:`admpcc.smoothed`), and::

    x̄_{i+1} = x̄_i + g(x̄_i, ū_i; eta),   θ̄_{i+1} = θ̄_i + dt v̄_i,   l(q) = sum_{i<H} l_i

with ``g`` the Rust core's RK4 over ``dt`` in the MPCC's ``M`` sub-steps (so the MPCC predicts
this loop exactly) and ``l_i`` the stage cost of :mod:`admpcc.diff.loss`.

Gradient (SPEC §5: the total derivative). With ``X_q = dx̄/dq`` (7 x 3), ``Θ_q = dθ̄/dq`` (1 x 3)::

    dū/dq = ∂π/∂q + ∂π/∂x0 X_q + ∂π/∂θ0 Θ_q        (the same for v̄)
    X_q <- (I + ∂g/∂x) X_q + ∂g/∂u dū/dq,   Θ_q <- Θ_q + dt dv̄/dq
    dl/dq = sum_i ∂l_i/∂x X_q + ∂l_i/∂θ Θ_q + ∂l_i/∂v dv̄/dq.

``truncated=True`` is the paper's eq. 7 for comparison: ``dū/dq = ∂π/∂q`` only.

Proximal centres: the first rollout centres ``P_j`` at ``z^(0)``, a solution of the smoothed
MPCC: at stage 0 the MPCC's solution (from a coasting start; its multipliers start ``P_j``), at
every later stage the solution of ``P_j`` centred at its own start, the previous stage's ``P_j``
solution one period on (:meth:`admpcc.smoothed.SmoothedProblem.shifted`, the MPC warm start),
and ``P_j`` centred at ``z^(0)`` is the stage's policy (where a solve fails, the MPCC's solution
is the centre). A later rollout takes the ``P_j`` solutions of the last accepted one, stage by
stage, and starts from their first-order prediction ``z + shift + dz/dp Δp`` (``shift``: the
change from re-centring ``P_j`` at its own solution, :class:`admpcc.smoothed.PjSolution`;
``Δp``: the change of ``q, x̄_i, θ̄_i``). In Algorithm 1 (``recentre``) a stage where that fails
(``RECENTRE_AFTER`` Newton iterations, then the barrier continuation), and every later stage of
the rollout, is centred as in a first rollout: a failed prediction is usually followed by more
(hard stages come in runs), and going back to the old centres at the next stage fails more
often. The gradient stays exact: each stage's centre is held fixed either way. The
finite-difference checks do not re-centre, so that ``l(q)`` is one smooth function. For the same
reason, once a stage needed the barrier continuation, every later stage of the rollout starts
with it (from ``STICKY_MU0``) instead of first spending ``RECENTRE_AFTER`` iterations at
``eps1``, and from the previous stage's solution one period on (as a first rollout does)
instead of the prediction: the closed loop has then left the one the prediction was made along.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .. import _sim
from ..defaults import ITERS, Q0
from ..defaults import H as H_DEFAULT
from ..model import NX
from ..smoothed import NewtonFailure, SmoothedMPCC
from .algorithm import GAMMA0, Optimization, optimize
from .loss import stage_cost

RECENTRE_AFTER = 12
"""Newton iterations before the continuation and re-centring (module docstring)."""
STICKY_MU0 = 1e-4
"""The first barrier of a continuation that starts from the previous stage's solution (module
docstring): a decade above ``eps1``, since that start lies near the central path of a
neighbouring problem (a failed prediction's continuation starts at
:data:`admpcc.smoothed.problem.MU0`)."""


@dataclass
class Rollout:
    """One closed loop at ``q``: the loss, its gradient, the ``P_j`` solutions per stage (the next
    rollout's proximal centres), states, and the seconds spent in NLP solves and sensitivities."""

    q: np.ndarray
    loss: float
    grad: np.ndarray | None
    solutions: list
    x: np.ndarray  # (H+1, 7)
    theta: np.ndarray  # (H+1,)
    solve_s: float = 0.0
    sensitivity_s: float = 0.0
    newton_iterations: int = 0
    fallbacks: int = 0  # stages that the fallback continuation solved (SmoothedMPCC.solve)
    recentred: int | None = None  # the first stage centred at the MPCC's solution (recentre)
    stages: list = field(default_factory=list)  # per stage dg/dx, dg/du, dl_i/dx, dl_i/dθ, dl_i/dv


class DiffMPCC:
    """Closed-loop loss, its gradient in ``q`` and Algorithm 1 for one MPCC and track; the
    keyword arguments ``eps1``, ``eps2`` go to :class:`admpcc.smoothed.SmoothedMPCC`."""

    def __init__(self, mpcc, track, **smoothing):
        self.mpcc, self.track = mpcc, track
        self.smoothed = SmoothedMPCC(mpcc, **smoothing)
        self.dt, self.M, self._params = mpcc.config.dt, mpcc.config.M, mpcc.params
        lay = self.smoothed.layout
        self._policy_rows = np.array([*lay["x_u0"], lay["x_v0"]])
        self._scale = np.array([1.0, mpcc.params.m, 1.0])  # the NLP's input is Fa / m

    def rollout(self, x0, theta0: float, eta, q, H: int = H_DEFAULT, centres=None,
                truncated: bool = False, gradient: bool = True, predict=None,
                tol: float = 1e-8, recentre: bool = False) -> Rollout:
        """The closed loop from ``(x0, theta0)`` over ``H`` steps at weights ``q``.

        ``centres``: the ``P_j`` solutions of the previous rollout per stage (the proximal
        centres, held fixed); ``None`` centres each stage at ``z^(0)`` (module docstring).
        ``predict``: the ``Rollout`` that produced ``centres``, for the first-order warm start.
        ``tol``: Newton's tolerance on ``|r|_inf``. ``recentre``: from the first stage where
        ``P_j`` with the given centre fails, the stages are centred as in a first rollout; else
        that failure raises ``NewtonFailure`` (``P_j`` unsolved, fallback included), as may
        ``SingularKKT``. Without ``gradient``, :meth:`differentiate` adds it later.
        """
        q, eta = np.asarray(q, dtype=float), np.asarray(eta, dtype=float)
        x, theta = np.array(x0, dtype=float), float(theta0)
        out = Rollout(q=q, loss=0.0, grad=None, solutions=[], x=np.zeros((H + 1, NX)),
                      theta=np.zeros(H + 1))
        for i in range(H):
            out.x[i], out.theta[i] = x, theta
            t0 = time.perf_counter()
            sol = None
            if centres is not None:
                try:
                    after = out.solutions[-1] if out.solutions and out.solutions[-1].continued else None
                    sol = self._centred(x, theta, q, eta, centres[i], predict, i, tol, recentre, after)
                except NewtonFailure:
                    if not recentre:
                        raise
                    centres, out.recentred = None, i
            if sol is None and out.solutions and centres is None:
                sol = self._self_centred(x, theta, q, eta, out.solutions[-1], tol)
            if sol is None:
                sol = self._mpcc_centred(x, theta, q, eta, tol)
            t1 = time.perf_counter()
            u = sol.z[self._policy_rows[:2]] * self._scale[:2]
            v = float(sol.z[self._policy_rows[2]])
            g, gx, gu, _ = _sim.step_jacobians(x[None], u[None], eta, self.dt, self.M, self._params)
            x_next, theta_next = x + g[0], theta + self.dt * v
            l, dl_dx, dl_dth, dl_dv = stage_cost(self.track, x_next, theta_next, v)
            out.loss += l
            out.solve_s += t1 - t0
            out.sensitivity_s += time.perf_counter() - t1
            out.newton_iterations += sol.iterations
            out.fallbacks += sol.fallback
            out.solutions.append(sol)
            out.stages.append((gx[0], gu[0], dl_dx, dl_dth, dl_dv))
            x, theta = x_next, theta_next
        out.x[H], out.theta[H] = x, theta
        return self.differentiate(out, truncated) if gradient else out

    def differentiate(self, out: Rollout, truncated: bool = False) -> Rollout:
        """``out`` with its gradient ``dl/dq`` (module docstring) and every stage's
        sensitivities, which the next rollout's warm starts use; may raise ``SingularKKT``."""
        t0 = time.perf_counter()
        X_q, T_q, grad = np.zeros((NX, 3)), np.zeros(3), np.zeros(3)
        for sol, (gx, gu, dl_dx, dl_dth, dl_dv) in zip(out.solutions, out.stages):
            if sol.dz is None:
                self.smoothed.differentiate(sol)
            d = sol.dz[self._policy_rows] * self._scale[:, None]  # d(u, v)/d(q, x0, θ0)
            dpi = d[:, :3] if truncated else d[:, :3] + d[:, 3:10] @ X_q + np.outer(d[:, 10], T_q)
            X_q = X_q + gx @ X_q + gu @ dpi[:2]
            T_q = T_q + self.dt * dpi[2]
            grad += dl_dx @ X_q + dl_dth * T_q + dl_dv * dpi[2]
        out.grad = grad
        out.sensitivity_s += time.perf_counter() - t0
        return out

    def _centred(self, x, theta, q, eta, centre, predict, i, tol, recentre, after=None):
        """``P_j`` at one stage with the previous rollout's solution ``centre`` as proximal
        centre, from its first-order prediction, or where the previous stage ``after`` needed
        the continuation, by the continuation from ``after`` one period on (module docstring).
        With ``recentre`` the first Newton attempt is cut at ``RECENTRE_AFTER`` iterations and
        the fallback is not tried (the caller re-centres instead)."""
        limits = {"max_iter": RECENTRE_AFTER, "fallback": False} if recentre else {}
        if after is not None:
            w = self.smoothed.shifted(after)
            return self.smoothed.solve(x, theta, q, eta, centre.z, start=w["start"], lam=w["lam"],
                                       beta=w["beta"], tol=tol, sensitivities=False,
                                       continuation=True, mu0=STICKY_MU0, **limits)
        start = {"lam": centre.lam, "beta": centre.beta}
        if predict is not None and centre.dz is not None:
            dp = np.concatenate([q - predict.q, x - predict.x[i], [theta - predict.theta[i]]])
            start.update(start=centre.z + centre.shift + centre.dz @ dp,
                         lam=centre.lam + centre.lam_shift + centre.dlam @ dp)
        return self.smoothed.solve(x, theta, q, eta, centre.z, tol=tol, sensitivities=False,
                                   **start, **limits)

    def _self_centred(self, x, theta, q, eta, last, tol):
        """``P_j`` at one stage of a first (or re-centred) rollout from ``last``, the previous
        stage's solution, one period on (:meth:`SmoothedMPCC.shifted`): ``P_j`` centred at that
        start gives the centre ``z^(0)``, a solution of the smoothed MPCC, and ``P_j`` centred
        there is the stage's policy (module docstring); ``None`` where either fails."""
        w = self.smoothed.shifted(last)
        try:
            centre = self.smoothed.solve(x, theta, q, eta, w["start"], lam=w["lam"], beta=w["beta"],
                                         tol=tol, sensitivities=False, max_iter=RECENTRE_AFTER,
                                         fallback=False)
            return self.smoothed.solve(x, theta, q, eta, centre.z, lam=centre.lam, beta=centre.beta,
                                       tol=tol, sensitivities=False, fallback=False)
        except NewtonFailure:
            return None

    def _mpcc_centred(self, x, theta, q, eta, tol):
        """``P_j`` at one stage with the MPCC's solution (from a coasting start) as proximal
        centre, from it and its multipliers."""
        self.mpcc.reset(x, theta)
        self.mpcc.solve(x, theta, q, eta)
        mult = self.mpcc.plan_multipliers()
        start = {} if mult is None else dict(zip(("lam", "dual"), self.smoothed.multipliers(*mult)))
        return self.smoothed.solve(x, theta, q, eta, self.mpcc.plan_vector(), tol=tol,
                                   sensitivities=False, **start)

    def optimize(self, x0, theta0: float, eta, q0=Q0, H: int = H_DEFAULT, n_iter: int = ITERS,
                 gamma0: float = GAMMA0, tol: float = 1e-6) -> Optimization:
        """Algorithm 1 from ``q0`` (:func:`admpcc.diff.algorithm.optimize`)."""
        return optimize(self, x0, theta0, eta, q0, H, n_iter, gamma0, tol)
