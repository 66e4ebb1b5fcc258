"""Diff-MPCC (admpcc.diff): stage cost, closed-loop gradient against finite differences,
Algorithm 1 on a short horizon."""

import numpy as np
import pytest

from admpcc import Sim, SurfaceMap
from admpcc.defaults import Q0
from admpcc.diff import DiffMPCC, stage_cost
from admpcc.diff.check import FD_STEP_LOSS
from admpcc.model import ReferencePath, eta_from_mu
from admpcc.mpcc import MPCC, MPCCConfig

ETA = eta_from_mu(1.2)
H = 15


@pytest.fixture(scope="module", params=["kart", pytest.param("Oschersleben", marks=pytest.mark.needs_track)])
def circuit(request, kart):
    """The project's own kart track (every clone has it) and the paper's circuit where present."""
    return kart if request.param == "kart" else request.getfixturevalue("oschersleben")


@pytest.fixture(scope="module")
def diff(circuit):
    ref = ReferencePath.from_export(circuit.export(), half_width=4.0)
    return DiffMPCC(MPCC(ref, MPCCConfig()), circuit)


@pytest.fixture(scope="module")
def state(circuit, diff):
    """A state 3 s into a lap from 10 m/s at mu 1.2 (on Oschersleben, its first corner), from the
    plain MPCC."""
    sim = Sim(circuit, SurfaceMap(1.2), x0=circuit.start_state(0.0, 10.0), theta0=0.0,
              half_width=4.0)
    x, theta = sim.state, sim.theta
    diff.mpcc.reset(x, theta)
    for _ in range(60):
        info = sim.step(diff.mpcc.solve(x, theta, eta=ETA).u0)
        x, theta = info["state"], info["theta"]
    return x, theta


def test_stage_cost_derivatives(circuit):
    x, theta, v = np.array([10.0, 2.0, 0.3, 12.0, 0.1, 0.2, 0.05]), 37.0, 11.0
    xc, yc, *_ = circuit.point(theta)
    x[:2] = [xc + 1.3, yc - 0.7]
    _, dl_dx, dl_dth, dl_dv = stage_cost(circuit, x, theta, v)
    h = 1e-6

    def loss(dx=np.zeros(7), dth=0.0):  # without -400 v, which would swamp the differences' digits
        return stage_cost(circuit, x + dx, theta + dth, 0.0)[0]

    for k in (0, 1):
        e = h * np.eye(7)[k]
        assert dl_dx[k] == pytest.approx((loss(e) - loss(-e)) / (2 * h), rel=1e-6, abs=1e-8)
    assert dl_dth == pytest.approx((loss(dth=h) - loss(dth=-h)) / (2 * h), rel=1e-6)
    assert dl_dv == -400.0


def test_total_gradient_matches_central_differences(diff, state):
    x, theta = state
    q = np.array(Q0)
    first = diff.rollout(x, theta, ETA, q, H, tol=1e-10)
    total = diff.rollout(x, theta, ETA, q, H, centres=first.solutions, tol=1e-10)
    trunc = diff.rollout(x, theta, ETA, q, H, centres=first.solutions, truncated=True, tol=1e-10)
    fd = np.zeros(3)
    for j in range(3):
        h = FD_STEP_LOSS * q[j]
        loss = [diff.rollout(x, theta, ETA, q + s * h * np.eye(3)[j], H, centres=first.solutions,
                             gradient=False, tol=1e-10).loss for s in (1, -1)]
        fd[j] = (loss[0] - loss[1]) / (2 * h)
    assert np.max(np.abs(total.grad - fd)) / np.max(np.abs(fd)) < 1e-3
    # The paper's eq. 7 leaves out the policy's dependence on the state: visibly wrong.
    assert np.max(np.abs(trunc.grad - fd)) / np.max(np.abs(fd)) > 1e-2


def test_gradient_added_after_the_rollout_is_the_same(diff, state):
    x, theta = state
    first = diff.rollout(x, theta, ETA, np.array(Q0), H, tol=1e-10)
    args = dict(centres=first.solutions, predict=first, tol=1e-10)
    now = diff.rollout(x, theta, ETA, np.array(Q0) * 1.01, H, **args)
    later = diff.rollout(x, theta, ETA, np.array(Q0) * 1.01, H, gradient=False, **args)
    assert later.grad is None and later.loss == now.loss
    np.testing.assert_allclose(diff.differentiate(later).grad, now.grad, rtol=1e-12)


def test_algorithm_1_lowers_the_loss(diff, state):
    x, theta = state
    res = diff.optimize(x, theta, ETA, H=20, n_iter=4)
    accepted = [l for l, ok in zip(res.loss_iter, res.accepted) if ok]
    assert len(accepted) >= 2 and res.loss < res.loss_iter[0]
    assert all(b < a for a, b in zip(accepted, accepted[1:]))
    assert np.all(res.q > 0) and res.seconds > res.solve_s > 0


def test_a_stage_after_a_continuation_starts_from_the_previous_stage(diff, state):
    """After a stage that needed the continuation, the next stage's ``P_j`` (centred at the
    previous rollout's solution) is solved by the continuation from the previous stage's
    solution one period on, and reaches the solution that the prediction's start reaches."""
    x, theta = state
    q = np.array(Q0)
    first = diff.rollout(x, theta, ETA, q, 3, tol=1e-10)
    trial = diff.rollout(x, theta, ETA, q * 1.2, 3, centres=first.solutions, predict=first,
                         gradient=False, tol=1e-10)
    x1, theta1 = trial.x[1], float(trial.theta[1])
    predicted = diff._centred(x1, theta1, q * 1.2, ETA, first.solutions[1], first, 1, 1e-10, False)
    after = diff._centred(x1, theta1, q * 1.2, ETA, first.solutions[1], first, 1, 1e-10, False,
                          after=trial.solutions[0])
    assert after.continued and not after.fallback
    assert np.max(np.abs(after.z - predicted.z)) < 1e-6 * np.max(np.abs(predicted.z))
