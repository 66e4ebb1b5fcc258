"""Symbolic (CasADi) twin of the vehicle model of SPEC §1.

Notation, used across the package:

* ``x = [X, Y, phi, vx, vy, r, delta]``: pose in the world frame, body-frame velocities, yaw rate,
  steering angle (SI units).
* ``u = [ddelta, Fa]``: steering rate (rad/s) and drive/brake force (N).
* ``eta = [Dr, Cr, Br, Df, Cf, Bf, Ca]``: the road-surface (Pacejka) parameters, paper's order.
* ``g(x, u; eta)``: the increment of one control period, so that ``x_next = x + g``.

The equations and their order are those of the Rust core; the Rust core adds a low-speed
kinematic blend that is inactive for ``vx >= 1.5 m/s``, so the two agree only above that speed.

Discretisation: classic RK4 over ``dt`` with ``M`` equal sub-steps, zero-order hold on ``u``.
The MPCC uses ``M_MPCC = 3`` at ``dt = 0.05 s``: the smallest ``M`` whose discrete model is stable
over the envelope ``vx in [2, 50] m/s``, ``mu_max in [0.5, 1.3]``. At ``vx = 2`` the lateral
(vy, r) eigenvalues reach about -115 1/s; with ``M = 2`` the sub-step ``h lambda = -2.9`` is
outside RK4's stability interval (-2.79, 0). Against RK4 with 200 sub-steps, worst over a sweep of
the envelope (slip up to the tyre peak, yaw rate 0 and +-``mu g / vx``, full steering and
drive/brake force):

====  =====================  ==========  ====================================
M     increment error,       same,       spectral radius of the (vy, r) block
      all speeds             vx >= 5     of the step Jacobian, above exact
====  =====================  ==========  ====================================
1     6.0e-1                 1.2e-1      26   (unstable)
2     9.5e-2                 7.0e-3      0.85 (unstable)
3     2.3e-2                 1.2e-3      3.0e-3
4     5.6e-3                 3.6e-4      1.0e-3
6     9.0e-4                 6.7e-5      2.1e-4
====  =====================  ==========  ====================================

(error: ``|x_next - x_next_ref| / (|g_ref| + 5 % of the state scale)``, scales 10 m, 0.1 rad,
1 m/s, 1 rad/s.) ``tests/test_model_parity.py`` checks the claim.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..defaults import DT, M_MPCC
from .vehicle import NETA, NU, NX, VehicleParams, slip_angles


def default_params() -> VehicleParams:
    """The paper's car. Any object with ``m, Iz, lf, lr, Cr0, Cr2, g`` serves as ``params``."""
    return VehicleParams()


def dynamics(x, u, eta, params=None):
    """Continuous-time right-hand side ``dx/dt = f(x, u; eta)`` as a CasADi expression."""
    p = default_params() if params is None else params
    _, _, phi, vx, vy, r, delta = (x[i] for i in range(NX))
    ddelta, fa = u[0], u[1]
    dr_, cr_, br_, df_, cf_, bf_, ca_ = (eta[i] for i in range(NETA))
    wheelbase = p.lf + p.lr
    fz_f = p.m * p.g * p.lr / wheelbase
    fz_r = p.m * p.g * p.lf / wheelbase
    alpha_f, alpha_r = slip_angles(x, p, ca.atan2)
    ffy = fz_f * df_ * ca.sin(cf_ * ca.atan(bf_ * alpha_f))
    fry = fz_r * dr_ * ca.sin(cr_ * ca.atan(br_ * alpha_r))
    fx = ca_ * fa - p.Cr0 - p.Cr2 * vx**2
    return ca.vertcat(
        vx * ca.cos(phi) - vy * ca.sin(phi),
        vx * ca.sin(phi) + vy * ca.cos(phi),
        r,
        (fx - ffy * ca.sin(delta) + p.m * vy * r) / p.m,
        (fry + ffy * ca.cos(delta) - p.m * vx * r) / p.m,
        (p.lf * ffy * ca.cos(delta) - p.lr * fry) / p.Iz,
        ddelta,
    )


def rk4_increment(f, x, u, eta, dt: float, m_sub: int):
    """``g = x_next - x`` of RK4 with ``m_sub`` equal sub-steps of ``f``, ``u`` held constant."""
    h = dt / m_sub
    xi = x
    for _ in range(m_sub):
        k1 = f(xi, u, eta)
        k2 = f(xi + h / 2 * k1, u, eta)
        k3 = f(xi + h / 2 * k2, u, eta)
        k4 = f(xi + h * k3, u, eta)
        xi = xi + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return xi - x


@dataclass(frozen=True)
class VehicleModel:
    """CasADi Functions ``f(x, u, eta)``, ``step(x, u, eta) -> x_next`` and ``g = step - x``."""

    f: ca.Function
    step: ca.Function
    g: ca.Function
    dt: float
    M: int
    params: object


def build_model(params=None, dt: float = DT, M: int = M_MPCC) -> VehicleModel:
    """Build the SX Functions for the given vehicle, control period ``dt`` and ``M`` sub-steps."""
    p = default_params() if params is None else params
    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU)
    eta = ca.SX.sym("eta", NETA)
    f = ca.Function("f", [x, u, eta], [dynamics(x, u, eta, p)], ["x", "u", "eta"], ["xdot"])
    g_expr = rk4_increment(f, x, u, eta, dt, M)
    g = ca.Function("g", [x, u, eta], [g_expr], ["x", "u", "eta"], ["g"])
    step = ca.Function("step", [x, u, eta], [x + g_expr], ["x", "u", "eta"], ["x_next"])
    return VehicleModel(f=f, step=step, g=g, dt=dt, M=M, params=p)
