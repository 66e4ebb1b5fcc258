"""The Rust simulator core and the CasADi twin are one model: states and Jacobians agree to 1e-10."""

import numpy as np
import pytest
from test_model_parity import casadi_step_and_jacobians, random_states

from admpcc import _sim
from admpcc.defaults import DT, M_MPCC


@pytest.mark.parametrize("m_sub", [1, M_MPCC, 10])
def test_rust_and_casadi_steps_and_jacobians_agree(m_sub):
    samples = list(random_states(60, seed=11))
    x = np.array([s[0] for s in samples])
    u = np.array([s[1] for s in samples])
    for k, (xk, uk, eta) in enumerate(samples):
        g, jx, ju, je = _sim.step_jacobians(x[k:k + 1], u[k:k + 1], eta, DT, m_sub)
        x_next, cjx, cju, cje = casadi_step_and_jacobians(xk, uk, eta, DT, m_sub)
        scale = 1.0 + np.abs(x_next)
        np.testing.assert_array_less(np.abs(xk + g[0] - x_next) / scale, 1e-10)
        for rust, cas in ((jx[0], cjx), (ju[0], cju), (je[0], cje)):
            assert np.max(np.abs(rust - cas) / (1.0 + np.abs(cas))) < 1e-10


def test_rust_and_casadi_dynamics_agree():
    from admpcc.model.twin import build_model

    f = build_model().f
    for x, u, eta in random_states(100, seed=12):
        rust = _sim.dynamics(x, u, eta)
        cas = np.array(f(x, u, eta)).ravel()
        assert np.max(np.abs(rust - cas) / (1.0 + np.abs(cas))) < 1e-12
