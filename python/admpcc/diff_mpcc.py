"""Diff-MPCC: the MPCC's weights tuned on its own closed loop (paper eqs. 6-8, Algorithm 1, SPEC §5).

Notation (the paper's): ``H`` the long horizon, ``x̄_i, θ̄_i`` the closed loop's states and
progress, ``(ū_i, v̄_i) = π̄(x̄_i, θ̄_i; q, eta)`` the first input and progress rate of the smoothed
MPCC ``P_j`` (:mod:`admpcc.sensitivity`), and::

    x̄_{i+1} = x̄_i + g(x̄_i, ū_i; eta),   θ̄_{i+1} = θ̄_i + dt v̄_i,
    l(q) = sum_{i<H} l_i,   l_i = 0.01 e_c^2 + e_l^2 - 400 v̄_i   at (x̄_{i+1}, θ̄_{i+1}),

with ``g`` the Rust core's RK4 over ``dt`` in the MPCC's ``M`` sub-steps (so the MPCC predicts
this loop exactly) and ``e_c, e_l`` the paper's contour and lag errors against the track's own
spline (not the MPCC's linearisation): with ``t = (Xc', Yc')`` and ``Phi' = (Xc' Yc'' - Yc' Xc'')
/ |t|^2``, ``de_c/dθ = -Phi' e_l`` and ``de_l/dθ = Phi' e_c + |t|``.

Gradient (SPEC §5: the total derivative). With ``X_q = dx̄/dq`` (7 x 3), ``Θ_q = dθ̄/dq`` (1 x 3)::

    dū/dq = ∂π/∂q + ∂π/∂x0 X_q + ∂π/∂θ0 Θ_q        (the same for v̄)
    X_q <- (I + ∂g/∂x) X_q + ∂g/∂u dū/dq,   Θ_q <- Θ_q + dt dv̄/dq
    dl/dq = sum_i ∂l_i/∂x X_q + ∂l_i/∂θ Θ_q + ∂l_i/∂v dv̄/dq.

``truncated=True`` is the paper's eq. 7 for comparison: ``dū/dq = ∂π/∂q`` only.

Proximal centres: the first rollout centres ``P_j`` at ``z^(0)``, a solution of the smoothed
MPCC: at stage 0 the MPCC's solution (FATROP, from a coasting start; its multipliers start
``P_j``), at every later stage the solution of ``P_j`` centred at its own start, the previous
stage's ``P_j`` solution one period on (:meth:`SmoothedMPCC.shifted`, the MPC warm start), and
``P_j`` centred at ``z^(0)`` is the stage's policy (where a solve fails, the MPCC's solution is the
centre). Without the MPCC's solves (FATROP, about 11 iterations of 0.45 ms per stage) the first
rollout took 0.51 s against 0.78 s at theta 323.8 m of ``admpcc bench label``; the final ``l``
of Algorithm 1 at its 4 states moved by at most 47 (-525655 against -525608 at theta 98.8 m). A later rollout takes the ``P_j`` solutions of the
last accepted one, stage by stage, and starts from their first-order prediction
``z + shift + dz/dp Δp`` (``shift``: the change from re-centring ``P_j`` at its own solution,
:class:`admpcc.sensitivity.PjSolution`; ``Δp``: the change of ``q, x̄_i, θ̄_i``). In
Algorithm 1 (``recentre``) a stage where that fails (``RECENTRE_AFTER`` Newton iterations,
then the barrier continuation), and every later stage of the rollout, is centred as in a
first rollout: without this the
rollout was lost (fallbacks of 0.3-0.9 s, then a failed solve, on most candidates);
going back to the old centres at the next stage failed 3 times as often (runs of hard stages)
and cost a third more. The gradient stays exact: each stage's centre is held fixed either
way. Since the Newton iteration corrects the inertia of ``K`` (:mod:`admpcc.interior`), re-centring
is rare: 4 of the 36 later rollouts at the 4 states of ``admpcc bench label`` (all at theta
98.8 m), against 16 before.
The finite-difference checks do not re-centre, so that ``l(q)`` is one smooth function.
Hard stages come in runs: once a stage needed the barrier continuation, every later stage of
the rollout starts with it instead of first spending ``RECENTRE_AFTER`` iterations at ``eps1``
(at the 4 states of ``admpcc bench label``: 8.2 s per label against 9.0 s, and the same or a
lower final ``l`` at each state).

Algorithm 1 (``optimize``): projected gradient in ``log q`` on the box ``Q``:
``q <- Proj_Q(q exp(-gamma s / |s|_inf))``, ``s = q * dl/dq``, so ``gamma`` bounds the relative
change of every weight (a trust factor, at most ``GAMMA0``; it starts at ``GAMMA0 / 3``). Each
rollout evaluates the previous step's candidate; if ``l`` did not decrease (or a solve failed) the
candidate is rejected, the previous ``q`` and its centres are kept and ``gamma`` halves, else
``gamma`` grows by 1.5; the accepted ``l`` is monotone. ``n_iter`` rollouts in all (``H`` policy
evaluations each). A candidate is rolled out without sensitivities; only an accepted one that
another step follows is differentiated (:meth:`DiffMPCC.differentiate`), which spares the IFT
solves of rejected candidates and of the last rollout. The cautious first step keeps the next rollout's warm starts close: at the 4
states of ``admpcc bench label`` it gave a lower final ``l`` at every state than starting at
``GAMMA0`` (-523511 against -500580 at theta 98.8 m) with 6 rejected candidates instead of 15,
at the same time per label.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import _sim
from .sensitivity import NewtonFailure, SingularKKT, SmoothedMPCC

H_DEFAULT = 100
Q0 = (1.0, 1000.0, 250.0)
Q_LOW = np.array([0.01, 10.0, 10.0])  # the box Q: strictly positive, wide around Q0
Q_HIGH = np.array([100.0, 1e4, 2000.0])
GAMMA0 = 0.3  # largest change of log q per iteration (x1.35)
RECENTRE_AFTER = 12  # Newton iterations before the continuation and re-centring (module docstring)
W_CONTOUR, W_LAG, W_PROGRESS = 0.01, 1.0, 400.0  # SPEC §5 stage cost


def stage_cost(track, x: np.ndarray, theta: float, v: float):
    """``l_i`` at ``(x, theta)`` with progress rate ``v``; and its partial derivatives in ``x``,
    ``theta`` and ``v``."""
    xc, yc, dx, dy, ddx, ddy = track.point(theta)
    norm = np.hypot(dx, dy)
    c, s = dx / norm, dy / norm
    dphi = (dx * ddy - dy * ddx) / norm**2
    ex, ey = x[0] - xc, x[1] - yc
    e_c, e_l = s * ex - c * ey, -c * ex - s * ey
    dl_dx = np.zeros(7)
    dl_dx[0] = 2 * W_CONTOUR * e_c * s - 2 * W_LAG * e_l * c
    dl_dx[1] = -2 * W_CONTOUR * e_c * c - 2 * W_LAG * e_l * s
    dl_dtheta = -2 * W_CONTOUR * e_c * dphi * e_l + 2 * W_LAG * e_l * (dphi * e_c + norm)
    return W_CONTOUR * e_c**2 + W_LAG * e_l**2 - W_PROGRESS * v, dl_dx, dl_dtheta, -W_PROGRESS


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

    def add(self, rollout: "Rollout") -> None:
        self.solve_s += rollout.solve_s
        self.sensitivity_s += rollout.sensitivity_s
        self.newton_iterations += rollout.newton_iterations
        self.fallbacks += rollout.fallbacks
        self.recentred += rollout.recentred is not None


class DiffMPCC:
    """Closed-loop loss, its gradient in ``q`` and Algorithm 1 for one MPCC and track."""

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
        out = Rollout(q=q, loss=0.0, grad=None, solutions=[], x=np.zeros((H + 1, 7)),
                      theta=np.zeros(H + 1))
        for i in range(H):
            out.x[i], out.theta[i] = x, theta
            t0 = time.perf_counter()
            sol = None
            if centres is not None:
                try:
                    sol = self._centred(x, theta, q, eta, centres[i], predict, i, tol, recentre,
                                        bool(out.solutions) and out.solutions[-1].continued)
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
        X_q, T_q, grad = np.zeros((7, 3)), np.zeros(3), np.zeros(3)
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

    def _centred(self, x, theta, q, eta, centre, predict, i, tol, recentre, continuation=False):
        """``P_j`` at one stage with the previous rollout's solution ``centre`` as proximal
        centre, from its first-order prediction (module docstring). With ``recentre`` the first
        Newton attempt is cut at ``RECENTRE_AFTER`` iterations and the fallback is not tried (the
        caller re-centres instead)."""
        start = {"lam": centre.lam, "beta": centre.beta}
        if predict is not None and centre.dz is not None:
            dp = np.concatenate([q - predict.q, x - predict.x[i], [theta - predict.theta[i]]])
            start.update(start=centre.z + centre.shift + centre.dz @ dp,
                         lam=centre.lam + centre.lam_shift + centre.dlam @ dp)
        limits = {"max_iter": RECENTRE_AFTER, "fallback": False} if recentre else {}
        return self.smoothed.solve(x, theta, q, eta, centre.z, tol=tol, sensitivities=False,
                                   continuation=continuation, **start, **limits)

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

    def loss_and_grad(self, x0, theta0: float, eta, q, H: int = H_DEFAULT, truncated: bool = False,
                      z_prev=None):
        """``(l(q), dl/dq)``; ``z_prev``: proximal centres per stage (``PjSolution`` list, e.g.
        ``Rollout.solutions``), held fixed; ``None``: those of a first rollout."""
        r = self.rollout(x0, theta0, eta, q, H, centres=z_prev, truncated=truncated)
        return r.loss, r.grad

    def optimize(self, x0, theta0: float, eta, q0=Q0, H: int = H_DEFAULT, n_iter: int = 10,
                 gamma0: float = GAMMA0, tol: float = 1e-6) -> Optimization:
        """Algorithm 1 from ``q0`` with ``n_iter`` closed-loop rollouts (see the module docstring)."""
        started = time.perf_counter()
        q = np.clip(np.asarray(q0, dtype=float), Q_LOW, Q_HIGH)
        best = self.rollout(x0, theta0, eta, q, H, tol=tol)
        out = Optimization(q=q, loss=best.loss, q_iter=[q], loss_iter=[best.loss], accepted=[True])
        out.add(best)
        gamma = gamma0 / 3
        for k in range(n_iter - 1):
            s = best.q * best.grad
            if not np.any(s):
                break
            cand = np.clip(best.q * np.exp(-gamma * s / np.max(np.abs(s))), Q_LOW, Q_HIGH)
            try:
                trial = self.rollout(x0, theta0, eta, cand, H, centres=best.solutions, predict=best,
                                     tol=tol, recentre=True, gradient=False)
                ok = trial.loss < best.loss
                if ok and k < n_iter - 2:  # only an accepted candidate's gradient is used
                    self.differentiate(trial)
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
