"""The CasADi vehicle model against an independent numpy transcription of SPEC §1, and the MPCC's
choice of RK4 sub-steps ``M`` (see ``admpcc.model.twin``)."""

from functools import lru_cache

import casadi as ca
import numpy as np
import pytest

from admpcc.defaults import DT, M_MPCC
from admpcc.model import eta_from_mu
from admpcc.model.twin import build_model, default_params

P = default_params()


def numpy_rhs(x, u, eta):
    """SPEC §1 written out again in numpy, as a reference that shares no code with the model."""
    _, _, phi, vx, vy, r, delta = x
    dr_, cr_, br_, df_, cf_, bf_, ca_ = eta
    wb = P.lf + P.lr
    alpha_f = delta - np.arctan2(vy + P.lf * r, vx)
    alpha_r = np.arctan2(P.lr * r - vy, vx)
    ffy = P.m * P.g * P.lr / wb * df_ * np.sin(cf_ * np.arctan(bf_ * alpha_f))
    fry = P.m * P.g * P.lf / wb * dr_ * np.sin(cr_ * np.arctan(br_ * alpha_r))
    fx = ca_ * u[1] - P.Cr0 - P.Cr2 * vx**2
    return np.array([
        vx * np.cos(phi) - vy * np.sin(phi),
        vx * np.sin(phi) + vy * np.cos(phi),
        r,
        (fx - ffy * np.sin(delta) + P.m * vy * r) / P.m,
        (fry + ffy * np.cos(delta) - P.m * vx * r) / P.m,
        (P.lf * ffy * np.cos(delta) - P.lr * fry) / P.Iz,
        u[0],
    ])


def numpy_step(x, u, eta, dt, m_sub):
    h = dt / m_sub
    for _ in range(m_sub):
        k1 = numpy_rhs(x, u, eta)
        k2 = numpy_rhs(x + h / 2 * k1, u, eta)
        k3 = numpy_rhs(x + h / 2 * k2, u, eta)
        k4 = numpy_rhs(x + h * k3, u, eta)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


@lru_cache(maxsize=None)
def _step_and_jacobians(dt: float, m_sub: int) -> ca.Function:
    model = build_model(P, dt, m_sub)
    x, u, eta = ca.SX.sym("x", 7), ca.SX.sym("u", 2), ca.SX.sym("eta", 7)
    g = model.g(x, u, eta)
    return ca.Function("sj", [x, u, eta],
                       [x + g, ca.jacobian(g, x), ca.jacobian(g, u), ca.jacobian(g, eta)])


def casadi_step_and_jacobians(x, u, eta, dt=DT, M=M_MPCC):
    """``x_next`` and the Jacobians ``dg/dx, dg/du, dg/deta`` of the CasADi model, as numpy."""
    return tuple(np.array(a).ravel() if a.shape[1] == 1 else np.array(a)
                 for a in _step_and_jacobians(float(dt), int(M))(x, u, eta))


def random_states(n, seed=0, vx_range=(2.0, 50.0)):
    """States and inputs spread over the envelope, lateral states up to about the tyre peak."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        vx = rng.uniform(*vx_range)
        mu = rng.uniform(0.5, 1.3)
        eta = eta_from_mu(mu)
        peak_slip = np.tan(np.pi / (2 * eta[1])) / eta[2]
        x = np.array([rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-4, 4), vx,
                      vx * np.tan(rng.uniform(-1, 1) * peak_slip),
                      rng.uniform(-1, 1) * min(mu * 9.81 / vx, 2.0), rng.uniform(-0.4189, 0.4189)])
        u = np.array([rng.uniform(-0.4, 0.4), rng.uniform(-3.5, 3.5) * P.m])
        yield x, u, eta


def test_eta_from_mu_follows_spec():
    for mu in (0.5, 0.96, 1.2, 1.3):
        eta = eta_from_mu(mu)
        assert eta[0] == eta[3] == mu
        assert eta[1] == eta[4] == 1.6411
        assert eta[2] == eta[5] == pytest.approx(22.303 / (1.6411 * mu), rel=1e-14)
        assert eta[2] == pytest.approx(13.590 / mu, rel=1e-4)
        assert eta[6] == 0.9459


def test_rhs_matches_numpy_reference():
    f = build_model().f
    for x, u, eta in random_states(200):
        np.testing.assert_allclose(f(x, u, eta).full().ravel(), numpy_rhs(x, u, eta),
                                   rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("m_sub", [1, M_MPCC, 10])
def test_step_matches_numpy_reference(m_sub):
    for x, u, eta in random_states(100, seed=m_sub):
        x_next, *_ = casadi_step_and_jacobians(x, u, eta, DT, m_sub)
        np.testing.assert_allclose(x_next, numpy_step(x, u, eta, DT, m_sub), rtol=1e-11, atol=1e-11)


def test_jacobians_match_finite_differences():
    eps = 1e-6
    for x, u, eta in random_states(20, seed=7):
        _, jx, ju, je = casadi_step_and_jacobians(x, u, eta)
        for jac, arg in ((jx, 0), (ju, 1), (je, 2)):
            args = [x, u, eta]
            num = np.empty_like(jac)
            for k in range(args[arg].size):
                hi = [a.copy() for a in args]
                lo = [a.copy() for a in args]
                step = eps * max(1.0, abs(args[arg][k]))
                hi[arg][k] += step
                lo[arg][k] -= step
                g_hi = numpy_step(*hi, DT, M_MPCC) - hi[0]
                g_lo = numpy_step(*lo, DT, M_MPCC) - lo[0]
                num[:, k] = (g_hi - g_lo) / (2 * step)
            np.testing.assert_allclose(jac, num, rtol=1e-5, atol=1e-5 * np.abs(jac).max())


# -- the choice of M ------------------------------------------------------------------------------
SCALE = np.array([10.0, 10.0, 0.1, 1.0, 1.0, 1.0, 0.1])  # m, m, rad, m/s, m/s, rad/s, rad


def _envelope_grid():
    """Deterministic sweep: vx, mu, slip, yaw rate, steering and inputs at their extremes."""
    cols = []
    for vx in (2.0, 3.0, 5.0, 10.0, 20.0, 35.0, 50.0):
        for mu in (0.5, 0.8, 1.0, 1.3):
            eta = eta_from_mu(mu)
            peak_slip = np.tan(np.pi / (2 * eta[1])) / eta[2]
            for s in (-1.0, 0.0, 1.0):
                for rr in (-1.0, 0.0, 1.0):
                    for d in (-0.4189, 0.0, 0.4189):
                        x = [0.0, 0.0, 0.7, vx, vx * np.tan(s * peak_slip),
                             rr * min(mu * 9.81 / vx, 2.0), d]
                        for u in ((0.4, 3.5 * P.m), (-0.4, -3.5 * P.m)):
                            cols.append(np.concatenate([x, u, eta]))
    grid = np.array(cols).T
    return grid[:7], grid[7:9], grid[9:]


def _model_error(m_sub):
    """Worst increment error against RK4 with 200 sub-steps, and worst spectral-radius excess."""
    x, u, eta = _envelope_grid()
    n = x.shape[1]
    out = {}
    for m in (200, m_sub):
        # Lateral block (vy, r) of the discrete Jacobian: the part that goes unstable first.
        f = _step_and_jacobians(DT, m)
        sym = [ca.SX.sym("x", 7), ca.SX.sym("u", 2), ca.SX.sym("eta", 7)]
        x_next, jx, _, _ = f(*sym)
        lat = ca.Function("lat", sym, [x_next, ca.vec(jx[4:6, 4:6])]).map(n)
        xn, jl = (np.array(a) for a in lat(x, u, eta))
        rho = [np.abs(np.linalg.eigvals(np.eye(2) + jl[:, k].reshape(2, 2, order="F"))).max()
               for k in range(n)]
        out[m] = xn, np.array(rho)
    (x_ref, rho_ref), (x_m, rho_m) = out[200], out[m_sub]
    err = np.abs(x_m - x_ref) / (np.abs(x_ref - x) + 0.05 * SCALE[:, None])
    return err.max(), (rho_m - np.maximum(rho_ref, 1.0)).max()


def test_mpcc_substeps_are_the_smallest_stable_ones():
    """M_MPCC adds no growth above 0.5 % per step and stays within 3 %; M_MPCC - 1 is unstable
    (the numbers are in ``admpcc.model.twin``'s docstring)."""
    err, rho = _model_error(M_MPCC)
    assert err < 0.03 and rho < 0.005, (err, rho)
    _, rho_less = _model_error(M_MPCC - 1)
    assert rho_less > 0.5, rho_less
