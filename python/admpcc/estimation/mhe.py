"""Moving horizon estimation (MHE) of the road-surface parameters ``eta`` (paper eq. 4, SPEC §4).

At control step ``k`` the estimate is

    eta_k = argmin_{eta in Gamma}  sum_{tau=1}^{T-1} c^tau ||dx_{k-tau} - g(x_{k-tau}, u_{k-tau}; eta)||^2_W
                                   + sigma/2 ||eta - eta_gt||^2_S

with ``dx_i = x_{i+1} - x_i`` the measured increment, ``u_i`` the input the plant applied between
``x_i`` and ``x_{i+1}`` (the authors' code pairs each increment with the next input instead),
``g`` the model's increment over one period (RK4, ``substeps`` sub-steps, the MPCC's model),
``T`` the window (states), ``c < 1`` the forgetting factor and ``sigma`` the prior weight.

Choices (all documented here once):

* Parametrisation. With ``eta(mu)`` of SPEC §1 the cornering stiffness ``B C D`` does not depend
  on ``mu``; below the peak a tyre shows only that product, and even at the peak ``B``, ``C`` and
  ``D`` of one axle trade against each other almost freely. Measured on a window of a limit
  corner at ``mu = 0.6`` (T = 10, the scaling below), the seven-parameter Jacobian has singular
  values ``23.6, 21.1, 1.03, 0.043, 0.003, 0, 0``: two directions carry no information at all and
  two more almost none. The estimator therefore works on ``p = [D_r, D_f, Ca]`` (peak friction
  per axle and the drive gain; singular values ``12.1, 10.8, 1.03`` on the same window) and maps
  it to a full ``eta`` with ``C`` fixed and ``B`` tied by ``B C D = const`` per axle (the constants
  are read off ``eta_gt``). The cost is eq. 4 on that set: the data term and the prior
  ``||eta(p) - eta_gt||_S`` are evaluated on the full seven-vector; the Jacobian is
  ``dg/deta . deta/dp`` with ``dg/deta`` exact from the core.
* Gamma: ``D in [0.4, 1.5]`` on each axle (so ``B in [B C D / (1.5 C), B C D / (0.4 C)]``, about
  ``[9.1, 34.0]``), ``Ca in [0.5, 1.5] Ca_gt``; it holds ``eta(mu)`` for every ``mu in [0.5, 1.3]``
  with margin, so a low-friction estimate is never pinned to a bound.
* W (states): ``diag(1 / s_i^2)`` with ``s`` the increment that an acceleration error of
  ``accel_scale`` (default 0.05 g) causes in one period: ``a dt^2 / 2`` for X, Y, ``a dt`` for vx, vy,
  the same through the radius of gyration ``k = sqrt(Iz / m)`` for phi and r (yaw acceleration
  ``a / k``), and ``ddelta_max dt`` for delta (its increment does not depend on ``eta``). A unit
  residual in any state therefore means the same force error. ``accel_scale`` sets how much
  data outweighs the prior; measured with :func:`drive` (single / multi-surface settings):

  ================  ======================  ===========================  ===========================
  accel_scale       limit corner mu 0.6:    0.2 g corner on mu 0.7:      0.3 g corner on mu 0.7:
                    error after 4 s         drift from the prior         drift from the prior
  ================  ======================  ===========================  ===========================
  0.03 g            0.3 %                   2.6 % / 5.1 %                26 % / 34 %
  0.05 g (default)  0.9 %                   0.9 % / 1.8 %                12 % / 21 %
  0.1 g             3.3 %                   0.2 % / 0.5 %                3 % / 6 %
  0.2 g             13 % (prior too strong) 0.1 % / 0.1 %                0.8 % / 1.5 %
  ================  ======================  ===========================  ===========================

  In the 0.3 g corner the tyres work at 44 % of their peak and the "drift" is the estimator
  starting to see the low friction, which a racing controller wants.
* S (parameters): ``diag(1 / eta_gt^2)``, i.e. relative deviations from the prior.
* Solver: Gauss-Newton with a Levenberg-Marquardt damping and projection onto Gamma (a 3 x 3
  dense solve on the free variables, then clipping), warm-started at the last estimate. Each
  iteration is ONE batched ``step_jacobians`` call over the window, which yields the residuals
  of the trial point (accepted only if the cost falls) and the Jacobians for the next step. The
  iteration budget ``iters`` bounds the update time.
* Prior centre (``prior``): ``"paper"`` centres the prior at ``eta_gt`` always (eq. 4). Then the
  estimate falls back to the dry road's as soon as the tyres leave their peak, also on a wet
  patch. ``"identified"`` centres it at the last estimate made where a tyre worked at
  ``identified_utilisation`` or more of the estimate's peak (the usual MHE arrival cost: what
  the data last showed, not what the road was assumed to be); ``"map"`` the same, moved by the
  controller (:meth:`MHE.recentre`) to a friction map's value where the car is
  (:mod:`admpcc.grip`). ``reset`` returns the centre to ``eta_gt``.
* Samples with ``vx < v_min`` (2 m/s, the model's validity limit of SPEC §1) or non-finite values
  are left out (their ``tau`` slots stay empty); with no usable sample the estimate stays where
  it was (the prior at the start).

:func:`admpcc.estimation.identification.check` (``admpcc mhe check``) runs the identification cases on the Rust plant: limit
corners at several ``mu`` (single-surface settings), a step of ``mu`` in a limit corner
(multi-surface settings), and a straight and a gentle corner on a slippery road, where the prior
must hold because the tyres work far below their peak.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from .. import _sim
from ..defaults import DT, ETA_GT, M_MPCC
from ..model import NETA, VehicleParams, effective_peak_friction, tyre_friction
from .settings import MHEConfig

D_BOUNDS = (0.4, 1.5)
CA_BOUNDS_REL = (0.5, 1.5)
# Indices into eta = [Dr, Cr, Br, Df, Cf, Bf, Ca].
_D, _C, _B, _CA = np.array([0, 3]), np.array([1, 4]), np.array([2, 5]), 6
_AXLES = np.arange(2)


def utilisation(x, eta, params: VehicleParams | None = None) -> float:
    """The larger share of its peak friction ``D`` (of ``eta``) that either axle uses at ``x``."""
    mu_f, mu_r = tyre_friction(x, eta, params)
    return max(abs(mu_f) / eta[3], abs(mu_r) / eta[0])


class MHE:
    """Prior-regularised MHE with exponential forgetting; ``update`` once per control period.

    ``config``: the estimator's settings (:class:`MHEConfig`); ``eta_gt``: the prior's nominal
    centre; ``params``: the car; ``dt`` and ``substeps``: the control period and the model's RK4
    sub-steps (the MPCC's)."""

    def __init__(self, config: MHEConfig | None = None, *, eta_gt=ETA_GT, params: VehicleParams | None = None,
                 dt: float = DT, substeps: int = M_MPCC):
        config = MHEConfig() if config is None else config
        if not isinstance(config, MHEConfig):
            raise TypeError(f"config must be an MHEConfig, got {type(config).__name__}")
        self.config = config
        self.prior, self.identified_utilisation = config.prior, config.identified_utilisation
        self.params = params or VehicleParams()
        self.T, self.c, self.sigma, self.iters = config.T, config.c, config.sigma, config.iters
        self.dt, self.substeps, self.v_min = float(dt), int(substeps), config.v_min
        self.eta_gt = np.asarray(eta_gt, dtype=float).copy()
        self._c_axle = self.eta_gt[_C]
        self._bcd = self.eta_gt[_B] * self._c_axle * self.eta_gt[_D]
        self._eta_c = np.zeros(NETA)  # eta_of's template: the fixed C of both axles
        self._eta_c[_C] = self._c_axle
        self.p_gt = self.eta_gt[[0, 3, 6]].copy()
        self.lo = np.array([D_BOUNDS[0], D_BOUNDS[0], CA_BOUNDS_REL[0] * self.p_gt[2]])
        self.hi = np.array([D_BOUNDS[1], D_BOUNDS[1], CA_BOUNDS_REL[1] * self.p_gt[2]])
        a = config.accel_scale
        p = self.params
        k = math.sqrt(p.Iz / p.m)
        dt2 = self.dt * self.dt / 2.0
        self.state_scale = np.array([a * dt2, a * dt2, a / k * dt2, a * self.dt, a * self.dt,
                                     a / k * self.dt, p.ddelta_max * self.dt])
        self.reset()

    # -- parametrisation ---------------------------------------------------------------------

    def eta_of(self, p) -> np.ndarray:
        """Full ``eta`` of reduced ``p = [D_r, D_f, Ca]`` (``C`` fixed, ``B C D`` kept)."""
        eta = self._eta_c.copy()
        eta[_D] = p[:2]
        eta[_B] = self._bcd / (self._c_axle * eta[_D])
        eta[_CA] = p[2]
        return eta

    def _deta_dp(self, eta: np.ndarray) -> np.ndarray:
        j = np.zeros((NETA, 3))
        j[_D, _AXLES] = 1.0
        j[_B, _AXLES] = -eta[_B] / eta[_D]  # B = const / (C D)
        j[_CA, 2] = 1.0
        return j

    def reduce(self, eta) -> np.ndarray:
        """``p = [D_r, D_f, Ca]`` of a full ``eta`` (its ``B`` and ``C`` are ignored)."""
        eta = np.asarray(eta, dtype=float)
        return np.array([eta[0], eta[3], eta[6]])

    def in_gamma(self, eta, rtol: float = 1e-9) -> bool:
        """Whether ``eta`` lies in Gamma: ``p`` inside the box and ``B``, ``C`` on the tied curve."""
        p = self.reduce(eta)
        inside = bool(np.all(p >= self.lo) and np.all(p <= self.hi))
        return inside and np.allclose(self.eta_of(p), eta, rtol=rtol, atol=0.0)

    # -- state --------------------------------------------------------------------------------

    def reset(self) -> None:
        """Forgets the window; the estimate restarts at the prior."""
        self._x_last: np.ndarray | None = None
        self._window: deque = deque(maxlen=self.T - 1)  # (i, x_i, u_i, x_{i+1})
        self._k = -1  # index of the newest measured state
        self._p = self.p_gt.copy()
        self._centre = self.eta_gt.copy()  # the prior's centre
        self._lam = 1e-3
        self.last_iterations = 0

    def recentre(self, eta) -> None:
        """Centre the prior at ``eta`` (a full ``eta``; reduced to ``p`` and mapped back, so it
        stays in Gamma); with ``prior == "paper"`` the centre stays ``eta_gt``."""
        if self.prior != "paper" and np.all(np.isfinite(eta)):
            self._centre = self.eta_of(np.clip(self.reduce(eta), self.lo, self.hi))

    @property
    def prior_centre(self) -> np.ndarray:
        """Where the prior is centred now, a full ``eta``."""
        return self._centre.copy()

    @property
    def eta(self) -> np.ndarray:
        """The current estimate, a full ``eta`` (7,)."""
        return self.eta_of(self._p)

    @property
    def peak_friction(self) -> tuple[float, float, float]:
        """Effective peak friction of the estimate: ``(D_f, D_r, load-weighted mean)``."""
        return effective_peak_friction(self.eta, self.params)

    @property
    def effective_mu(self) -> float:
        """Load-weighted mean peak friction of the estimate."""
        return self.peak_friction[2]

    def update(self, x, u_prev) -> np.ndarray:
        """Pushes the measured state ``x`` and the input applied since the previous state; returns eta.

        The first call after ``reset`` only records ``x``. A non-finite ``x`` or ``u_prev`` drops
        the transitions that touch it; the estimate then rests on the others (or stays put).
        """
        x = np.asarray(x, dtype=float).reshape(7)
        u = np.asarray(u_prev, dtype=float).reshape(2)
        self._k += 1
        if not np.all(np.isfinite(x)):
            self._x_last = None
            return self.eta
        if self._x_last is not None and np.all(np.isfinite(u)) and self._x_last[3] >= self.v_min:
            self._window.append((self._k - 1, self._x_last, u, x))
        self._x_last = x
        # tau = k - i: a transition skipped (slow, non-finite) leaves a gap, not a shift of the weights.
        while self._window and self._k - self._window[0][0] > self.T - 1:
            self._window.popleft()
        if self._window:
            self._solve()
            if self.prior != "paper" and utilisation(x, self.eta, self.params) >= self.identified_utilisation:
                self._centre = self.eta
        return self.eta

    # -- the optimisation ---------------------------------------------------------------------

    def _evaluate(self, p: np.ndarray, X, U, dX, w):
        """Cost, scaled residual vector and its Jacobian in ``p`` at ``p`` (one core call)."""
        eta = self.eta_of(p)
        try:
            g, _, _, dg_deta = _sim.step_jacobians(X, U, eta, self.dt, self.substeps, self.params)
        except ValueError:
            return math.inf, None, None
        ok = np.isfinite(g).all(axis=1) & np.isfinite(dg_deta).reshape(len(g), -1).all(axis=1)
        if not ok.any():  # without data the prior alone would drag the estimate back: keep it
            return math.inf, None, None
        if not ok.all():  # a non-finite transition weighs nothing (its residual and rows zero)
            w, g = np.where(ok, w, 0.0), np.where(ok[:, None], g, dX)
            dg_deta = np.where(ok[:, None, None], dg_deta, 0.0)
        sw = np.sqrt(w)[:, None] / self.state_scale
        deta = self._deta_dp(eta)
        r_data = (dX - g) * sw
        j_data = (dg_deta @ deta) * -sw[:, :, None]
        ps = math.sqrt(self.sigma / 2.0)
        r_prior = ps * (eta - self._centre) / self.eta_gt
        j_prior = ps * deta / self.eta_gt[:, None]
        r = np.concatenate([r_data.ravel(), r_prior])
        j = np.concatenate([j_data.reshape(-1, 3), j_prior])
        return float(r @ r), r, j

    def _step(self, p, r, j):
        """Damped, box-projected Gauss-Newton step from ``p`` (free variables: not blocked at a bound)."""
        grad = j.T @ r
        h = j.T @ j
        free = ~(((p <= self.lo) & (grad > 0)) | ((p >= self.hi) & (grad < 0)))
        step = np.zeros(3)
        if free.any():
            hf = h if free.all() else h[free][:, free]
            hf.flat[:: hf.shape[0] + 1] += self._lam * (hf.diagonal() + 1e-12)
            try:
                step[free] = np.linalg.solve(hf, -grad[free])
            except np.linalg.LinAlgError:
                return p
        cand = np.clip(p + step, self.lo, self.hi)
        return cand if np.isfinite(cand).all() else p

    def _solve(self) -> None:
        X = np.array([t[1] for t in self._window])
        U = np.array([t[2] for t in self._window])
        dX = np.array([t[3] for t in self._window]) - X
        w = self.c ** np.array([self._k - t[0] for t in self._window], dtype=float)
        best_p, best_cost, best_r, best_j = self._p, math.inf, None, None
        trial = self._p
        self.last_iterations = 0
        for _ in range(self.iters):
            cost, r, j = self._evaluate(trial, X, U, dX, w)
            self.last_iterations += 1
            if cost < best_cost:
                best_p, best_cost, best_r, best_j = trial, cost, r, j
                self._lam = max(self._lam / 3.0, 1e-6)
            else:
                self._lam = min(self._lam * 4.0, 1e6)
            if best_r is None:
                break
            trial = self._step(best_p, best_r, best_j)
            if np.array_equal(trial, best_p):
                break
        self._p = best_p
