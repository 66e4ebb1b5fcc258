"""Newton's method on the smoothed MPCC ``P_j`` (:mod:`admpcc.sensitivity`): a primal-dual
interior-point method with a fixed barrier ``eps1``.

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
``|r|_inf <= tol`` or, when no longer converging, at the rounding level of ``r`` (``_STALL``),
where active rows ``1e-9`` from their bounds leave ``r`` known only to ``1e-5``-``1e-3``.
"""

from __future__ import annotations

import numpy as np

from .kkt import SingularKKT

_TAU = 0.999  # fraction to the boundary a step may use
PUSH = 1e-9  # relative distance to a bound under which a start is moved inside
_KAPPA = 1e10  # how far beta may stray from mu / s (IPOPT's kappa_Sigma; 1e6: 10 % more iterations)
# Newton stops short of tol when it cannot reduce |r| any more and |r| is below its rounding
# level (``_exact``'s "noise", at least _STALL): the distance d = b - g of a row is known to
# eps_mach (|g| + |b|), so its barrier term eps1 / d to eps1 eps_mach (|g| + |b|) / d^2. An edge
# row held by its exact penalty (multiplier 1e4 in f, d = 1e-9 m, |g| ~ 1 m) is known to 1e-3
# (the estimate allows 100 roundings: the terms of r are sums of many, and floors of 30 times a
# single rounding were measured).
_STALL = 1e-5
_NOISE_MAX = 1e-2  # largest rounding level looked for (1e-3 seen)


class NewtonFailure(RuntimeError):
    """Newton's method on ``P_j`` did not converge (or found no interior start)."""


def _step_to_boundary(value: np.ndarray, change: np.ndarray) -> float:
    """Largest step in (0, 1] along ``change`` keeping each positive ``value`` above ``1 - _TAU``
    of itself (the fraction-to-boundary rule)."""
    shrink = change < 0
    return float(min(1.0, _TAU * np.min(value[shrink] / -change[shrink], initial=np.inf)))


class InteriorPoint:
    """The Newton iteration of :class:`admpcc.sensitivity.SmoothedMPCC`, which provides the
    structure: ``eps1, eps2``, sizes ``nz, ng, n_in``, inequality rows of ``g`` (``_rows``) and
    bounded variables (``_xb``) with the signs ``_sign`` and bounds ``_bound`` of their
    distances and the scales ``_scale``, the equality rows ``_eq`` and right-hand sides
    ``_eq_rhs``, the row and column of each nonzero of the Jacobian (``_jrow``, ``_jcol``), the
    MPCC's functions ``_f, _grad_f, _jac_g, _hess_l`` and the KKT matrix ``kkt``."""

    # -- evaluation ---------------------------------------------------------------------------
    def _distances(self, z, g) -> np.ndarray:
        return self._sign * (np.concatenate([g[self._rows], z[self._xb]]) - self._bound)

    def _evaluate(self, z: np.ndarray, p: np.ndarray, zc: np.ndarray):
        """The smooth part of ``P_j`` at ``z``: distances ``d(z)`` of every inequality (of either
        sign), the Jacobian nonzeros of ``g``, ``h_eq``, value and gradient of ``f + eps2/2
        |z - zc|^2``; ``None`` where any is not finite."""
        g, jnz = self._jac_g(z, p)
        dz = z - zc
        pt = {"z": z, "jnz": jnz, "d": self._distances(z, g), "h_eq": g[self._eq] - self._eq_rhs,
              "grad0": self._grad_f(z, p)[0] + self.eps2 * dz,
              "f0": self._f(z, p)[0][0] + self.eps2 / 2 * (dz @ dz)}
        # One sum is finite exactly when all its terms are (short of overflow near 1e308).
        return pt if np.isfinite(jnz.sum() + pt["d"].sum() + pt["grad0"].sum() + pt["f0"]) else None

    def _jt(self, jnz: np.ndarray, w: np.ndarray) -> np.ndarray:
        """``J' w`` for the Jacobian of ``g`` with nonzeros ``jnz`` (bincount: a third of the
        time of a scipy product, whose dispatch dominates at this size)."""
        return np.bincount(self._jcol, weights=jnz * w[self._jrow], minlength=self.nz)

    def _stationarity(self, pt: dict, lam, beta):
        """``grad_z (f + eps2/2 |z - zc|^2 + lam' h_eq - beta' d)`` and the multipliers on the rows
        of ``g`` it uses (for ``nlp_hess_l``)."""
        on_g = self._on_g(lam, beta)
        return pt["grad0"] + self._jt(pt["jnz"], on_g) - np.bincount(
            self._xb, self._sign[self.n_in:] * beta[self.n_in:], self.nz), on_g

    def _on_g(self, lam, beta) -> np.ndarray:
        """The multipliers on the rows of ``g``: ``lam`` on the equality rows, ``-sign beta`` on
        the inequality rows."""
        n_in = self.n_in
        on_g = np.bincount(self._rows, weights=-self._sign[:n_in] * beta[:n_in], minlength=self.ng)
        on_g[self._eq] = lam
        return on_g

    def _grad_d(self, pt: dict, v: np.ndarray) -> np.ndarray:
        """``sum_i v_i grad d_i``."""
        sv = self._sign * v
        return (self._jt(pt["jnz"], np.bincount(self._rows, weights=sv[: self.n_in], minlength=self.ng))
                + np.bincount(self._xb, sv[self.n_in:], self.nz))

    def _distance_change(self, pt: dict, dz: np.ndarray) -> np.ndarray:
        """``sum_j dz_j grad d_i``: the change of the distances along ``dz``, linearised."""
        jdz = np.bincount(self._jrow, weights=pt["jnz"] * dz[self._jcol], minlength=self.ng)
        return self._sign * np.concatenate([jdz[self._rows], dz[self._xb]])

    def _exact(self, pt: dict, lam) -> dict | None:
        """The residual ``r`` of ``P_j`` (barrier multipliers ``eps1 / d(z)``) at ``(pt, lam)``,
        its rounding level ``noise`` and multipliers on ``g``; ``None`` unless strictly interior."""
        d = pt["d"]
        if not np.all(d > 0):
            return None
        grad, on_g = self._stationarity(pt, lam, self.eps1 / d)
        r = np.concatenate([grad, pt["h_eq"]])
        out = {"r": r, "norm": np.linalg.norm(r), "inf": np.max(np.abs(r)), "on_g": on_g, "noise": _STALL}
        if _STALL < out["inf"] <= _NOISE_MAX:  # the rounding level matters only there
            value = np.abs(self._sign * d + self._bound) + np.abs(self._bound)  # |g| + |b|
            spread = 100 * 2.2e-16 * self.eps1 * value / d**2
            noise = self._grad_d({"jnz": np.abs(pt["jnz"])}, self._sign * spread)
            out["noise"] = max(_STALL, float(noise.max()))
        return out

    # -- Newton's method ----------------------------------------------------------------------
    def _newton(self, z, lam, p, zc, tol: float, max_iter: int, beta=None, dual=None, mu0=None):
        """Newton's method on ``P_j`` from ``(z, lam)`` (module docstring); returns ``(z, lam,
        evaluation, exact residual, iterations)``.

        Start: ``s = max(d(z), floor)``, floor ``eps1 / beta`` for the multipliers ``beta`` of
        a ``P_j`` solution, else ``PUSH`` (relative); ``beta`` from it, or at least the
        solver's ``dual``, or ``mu / s``. Step: ``K`` with weights ``beta / s`` and the
        Hessian at the primal multipliers ``mu / s`` (at ``beta`` it failed from MPCC starts
        that the iteration without slacks solved); fraction-to-boundary on ``s`` (primal) and
        ``beta`` (dual, not backtracked); backtracking until the residual norm or the merit
        ``f - mu sum log s + nu (|h_eq|_1 + |d - s|_1)`` decreases enough (Armijo); then ``s``
        is reset to ``d(z)`` where positive and ``beta`` kept within ``_KAPPA`` of ``mu / s``.
        ``mu0``: barrier continuation from ``mu0`` to ``eps1``, divided by 10 whenever the
        residual of its problem is below ``10 mu``.
        """
        pt = self._evaluate(z, p, zc)
        if pt is None:
            raise NewtonFailure("the functions are not finite at the start")
        mu = self.eps1 if mu0 is None else max(mu0, self.eps1)
        s = np.maximum(pt["d"], PUSH * self._scale if beta is None else self.eps1 / beta)
        known = beta if beta is not None else dual
        beta = mu / s if known is None else np.maximum(known, mu / s)
        nu, last, norm = 0.0, np.inf, self._norm(pt, lam, s, beta, mu)
        for it in range(max_iter + 1):
            ex = self._exact(pt, lam) if mu == self.eps1 else None
            stalled = ex is not None and ex["inf"] <= ex["noise"] and ex["norm"] > 0.5 * last
            if ex is not None and (ex["inf"] <= tol or stalled):
                return z, lam, pt, ex, it
            last = np.inf if ex is None else ex["norm"]
            if it == max_iter:
                break
            r_z, r_c = self._stationarity(pt, lam, beta)[0], pt["d"] - s
            if mu > self.eps1 and max(np.max(np.abs(r_z)), np.max(np.abs(pt["h_eq"])), np.max(np.abs(r_c)),
                                      np.max(np.abs(beta * s - mu))) <= 10 * mu:
                mu = max(self.eps1, mu / 10)
                norm = self._norm(pt, lam, s, beta, mu)
            sigma = beta / s
            on_g = self._on_g(lam, mu / s)
            self.kkt.assemble(self._hess_l(z, p, 1.0, on_g)[-1], pt["jnz"], sigma)
            v = beta - mu / s + sigma * r_c
            dw = self.kkt.solve(-np.concatenate([r_z + self._grad_d(pt, v), pt["h_eq"]]))
            if not np.all(np.isfinite(dw)):
                raise SingularKKT("KKT matrix is singular: non-finite Newton step")
            dz, dlam = dw[: self.nz], dw[self.nz:]
            ds = self._distance_change(pt, dz) + r_c
            dbeta = mu / s - beta - sigma * ds
            beta_t = beta + _step_to_boundary(beta, dbeta) * dbeta
            nu = max(nu, 1.1 * max(np.max(np.abs(lam + dlam)), np.max(beta_t)) + 1.0)
            step = self._line_search(pt, lam, s, beta_t, norm, (dz, dlam, ds), nu, mu, p, zc)
            if step is None:
                if ex is not None and ex["inf"] <= ex["noise"]:
                    return z, lam, pt, ex, it
                break
            alpha, pt, norm = step
            z, lam, s = pt["z"], lam + alpha * dlam, np.where(pt["d"] > 0, pt["d"], s + alpha * ds)
            beta = np.clip(beta_t, mu / (_KAPPA * s), _KAPPA * mu / s)
        raise NewtonFailure(f"no convergence in {it} iterations, |r|_inf "
                            f"{np.nan if ex is None else ex['inf']:.2e}")

    def _norm(self, pt: dict, lam, s, beta, mu: float) -> float:
        """Norm of the interior-point residual: stationarity, ``h_eq``, ``d - s``, ``beta - mu / s``."""
        return float(np.linalg.norm(np.concatenate([self._stationarity(pt, lam, beta)[0], pt["h_eq"],
                                                    pt["d"] - s, beta - mu / s])))

    def _line_search(self, pt: dict, lam, s, beta_t, norm: float, step, nu: float, mu: float, p, zc):
        """Backtracking from the fraction-to-boundary step: ``(alpha, evaluation, norm)`` or ``None``."""
        dz, dlam, ds = step
        infeas = np.abs(pt["h_eq"]).sum() + np.abs(pt["d"] - s).sum()
        merit = pt["f0"] - mu * np.log(s).sum() + nu * infeas
        slope = pt["grad0"] @ dz - mu * np.sum(ds / s) - nu * infeas
        longest = alpha = _step_to_boundary(s, ds)
        while alpha >= 1e-8 * longest:
            trial = self._evaluate(pt["z"] + alpha * dz, p, zc)
            if trial is not None:
                s_t = s + alpha * ds
                t_norm = self._norm(trial, lam + alpha * dlam, s_t, beta_t, mu)
                t_merit = (trial["f0"] - mu * np.log(s_t).sum()
                           + nu * (np.abs(trial["h_eq"]).sum() + np.abs(trial["d"] - s_t).sum()))
                if (t_norm <= (1 - 1e-4 * alpha) * norm
                        or (slope < 0 and t_merit <= merit + 1e-4 * alpha * slope)):
                    return alpha, trial, t_norm
            alpha /= 2
        return None
