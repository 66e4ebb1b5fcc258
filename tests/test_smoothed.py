"""P_j (admpcc.smoothed): IFT sensitivities against finite differences, Remark 1's check."""

import numpy as np
import pytest

from admpcc import Sim, SurfaceMap
from admpcc.model import ReferencePath, eta_from_mu
from admpcc.mpcc import MPCC, MPCCConfig
from admpcc.smoothed import SingularKKT, SmoothedMPCC
from admpcc.smoothed.sparsity import Buffered

ETA = eta_from_mu(1.2)
Q = np.array([1.0, 1000.0, 250.0])


@pytest.fixture(scope="module", params=["kart", pytest.param("Oschersleben", marks=pytest.mark.needs_track)])
def circuit(request, kart):
    """The project's own kart track (every clone has it) and the paper's circuit where present."""
    return kart if request.param == "kart" else request.getfixturevalue("oschersleben")


@pytest.fixture(scope="module")
def ref(circuit):
    return ReferencePath.from_export(circuit.export(), half_width=4.0)


@pytest.fixture(scope="module")
def state(circuit, ref):
    """A state 2 s into a lap from 10 m/s at mu 1.2, driven by the plain MPCC on the Rust plant."""
    mpcc = MPCC(ref, MPCCConfig())
    sim = Sim(circuit, SurfaceMap(1.2), x0=circuit.start_state(0.0, 10.0), theta0=0.0,
              half_width=4.0)
    x, theta = sim.state, sim.theta
    mpcc.reset(x, theta)
    for _ in range(40):
        info = sim.step(mpcc.solve(x, theta, eta=ETA).u0)
        x, theta = info["state"], info["theta"]
    return x, theta


def _centre(mpcc, x, theta):
    mpcc.reset(x, theta)
    mpcc.solve(x, theta, Q, ETA)
    return mpcc.plan_vector(), mpcc.plan_multipliers()


def _smoothed_at(ref, state, config=None):
    """``P_j`` for the MPCC with ``config`` at ``state``: ``(smoothed, centre, lam, dual)``, the
    MPCC's solution as proximal centre and its multipliers as the start."""
    mpcc = MPCC(ref, config or MPCCConfig())
    smoothed = SmoothedMPCC(mpcc)
    centre, mult = _centre(mpcc, *state)
    return (smoothed, centre, *smoothed.multipliers(*mult))


def test_dz_dq_dx0_dtheta0_match_central_differences(ref, state):
    smoothed, centre, lam, dual = _smoothed_at(ref, state)
    x, theta = state
    sol = smoothed.solve(x, theta, Q, ETA, centre, lam=lam, dual=dual, tol=1e-10)
    assert sol.condition < 1e6

    def solution(dq=np.zeros(3), dx=np.zeros(7), dth=0.0):
        return smoothed.solve(x + dx, theta + dth, Q + dq, ETA, centre, start=sol.z, lam=sol.lam,
                              beta=sol.beta, tol=1e-10, sensitivities=False).z

    directions = [(j, {"dq": h * np.eye(3)[j]}) for j, h in enumerate(1e-4 * Q)]
    directions += [(3 + k, {"dx": 1e-5 * np.eye(7)[k]}) for k in (0, 3, 5)]  # X, vx, yaw rate
    directions += [(10, {"dth": 1e-5})]
    for col, step in directions:
        h = np.max(np.abs(np.concatenate([np.ravel(v) for v in step.values()])))
        fd = (solution(**step) - solution(**{k: -np.asarray(v) for k, v in step.items()})) / (2 * h)
        err = np.max(np.abs(sol.dz[:, col] - fd)) / np.max(np.abs(fd))
        assert err < 1e-4, (col, err)


def test_later_differentiation_and_continuation_give_the_same_solution(ref, state):
    smoothed, centre, lam, dual = _smoothed_at(ref, state)
    x, theta = state
    now = smoothed.solve(x, theta, Q, ETA, centre, lam=lam, dual=dual, tol=1e-10)
    later = smoothed.solve(x, theta, Q, ETA, centre, lam=lam, dual=dual, tol=1e-10, sensitivities=False)
    assert later.dz is None and not later.continued
    smoothed.differentiate(later)
    for key in ("dz", "dlam", "shift", "lam_shift"):
        np.testing.assert_allclose(getattr(later, key), getattr(now, key), rtol=0, atol=1e-12)
    # The barrier continuation from the start reaches the same solution of P_j.
    cont = smoothed.solve(x, theta, Q, ETA, centre, lam=lam, dual=dual, tol=1e-10,
                          sensitivities=False, continuation=True)
    assert cont.continued and not cont.fallback
    assert np.max(np.abs(cont.z - now.z)) < 1e-6 * np.max(np.abs(now.z))


def test_singular_kkt_is_reported(ref, state):
    # No cost on the inputs and the progress rate and almost no smoothing: the Hessian block of
    # the inputs is of the order of eps1, K is singular to working precision.
    mpcc = MPCC(ref, MPCCConfig(r_ddelta=0.0, r_accel=0.0))
    smoothed = SmoothedMPCC(mpcc, eps1=1e-10, eps2=0.0)
    x, theta = state
    centre, _ = _centre(mpcc, x, theta)
    with pytest.raises(SingularKKT):
        smoothed.solve(x, theta, np.zeros(3), ETA, centre)


def test_smoothed_policy_is_close_to_the_mpcc(ref, state):
    smoothed, centre, lam, dual = _smoothed_at(ref, state, MPCCConfig(tol=1e-8))
    x, theta = state
    sol = smoothed.solve(x, theta, Q, ETA, centre, lam=lam, dual=dual)
    lay = smoothed.layout
    rows = np.append(lay["x_u0"], lay["x_v0"])
    # ddelta (rad/s), Fa / m (m/s^2), v (m/s): the barrier's and the proximal term's bias
    assert np.allclose(sol.z[rows], centre[rows], atol=[2e-3, 2e-2, 2e-2])


def test_stagewise_kkt_solve_matches_a_dense_solve(ref, state):
    smoothed, centre, lam, dual = _smoothed_at(ref, state)
    x, theta = state
    sol = smoothed.solve(x, theta, Q, ETA, centre, lam=lam, dual=dual, tol=1e-10)
    *_, on_g, jnz, d = sol.problem  # K of the IFT, assembled here from the solver's Hessian
    hess = Buffered(smoothed.mpcc.nlp()["nlp_hess_l"])(sol.z, sol.p, 1.0, on_g)[-1]
    kkt = smoothed.kkt
    kkt.assemble(hess, jnz, smoothed.eps1 / d**2)
    rhs = np.random.default_rng(0).standard_normal((kkt.K.shape[0], 3))
    # The reference: LU of the symmetrically equilibrated K (raw condition number ~1e16).
    scale = 1 / np.sqrt(np.abs(kkt.K).max(axis=0).toarray().ravel())
    dense = scale[:, None] * np.linalg.solve(scale[:, None] * kkt.K.toarray() * scale, scale[:, None] * rhs)
    riccati = kkt.solve(rhs)
    assert np.max(np.abs(riccati - dense)) <= 1e-8 * np.max(np.abs(dense))
    np.testing.assert_allclose(kkt.solve(rhs[:, 0]), riccati[:, 0], rtol=0, atol=1e-12 * np.max(np.abs(dense)))
    with pytest.raises(ValueError, match="rhs must have shape"):
        kkt.rust.solve(kkt.K.data, rhs[:-1])
    with pytest.raises(ValueError, match="data must have shape"):
        kkt.rust.solve(kkt.K.data[:-1], rhs)
    # Remark 1's numbers, against their definition in numpy.
    Ks = scale[:, None] * kkt.K.toarray() * scale
    condition = np.abs(Ks).sum(axis=0).max() * np.abs(riccati[:, -1] / scale).sum() / np.abs(scale * rhs[:, -1]).sum()
    got = kkt.rust.check(rhs, riccati)
    assert got[0] == pytest.approx(condition, rel=1e-10)
    assert 1 < got[0] < 1e10 and got[1] < 1e-15  # a backward-stable solve
    # The residual is the equilibrated system's: it sees an error in any row, here in a row of
    # small entries that K's own barrier entries (near 1e13) would hide.
    bad = riccati.copy()
    row = int(np.argmax(scale))
    bad[row] += 1e-6 * np.abs(bad[row]).max()
    xs, bs = bad / scale[:, None], scale[:, None] * rhs
    residual = np.linalg.norm(Ks @ xs - bs) / (np.linalg.norm(Ks) * np.linalg.norm(xs) + np.linalg.norm(bs))
    assert kkt.rust.check(rhs, bad)[1] == pytest.approx(residual, rel=1e-6)
    assert residual > 1e-12
    with pytest.raises(ValueError, match="must both have shape"):
        kkt.rust.check(rhs, riccati[:, :2])


def test_shifted_solution_starts_the_next_period(ref, state):
    """``shifted`` maps like to like (stage i takes stage i + 1), and ``P_j`` one period later,
    centred at that start, converges from it to the policy the MPCC's solution gives there."""
    smoothed, centre, lam, dual = _smoothed_at(ref, state)
    x, theta = state
    sol = smoothed.solve(x, theta, Q, ETA, centre, lam=lam, dual=dual, sensitivities=False)
    w = smoothed.shifted(sol)
    off = smoothed.layout["stages"]["offsets"]
    assert np.array_equal(w["start"][: off[-3]], sol.z[off[1]: off[-2]])
    moved = smoothed._shift_in != np.arange(smoothed._shift_in.size)
    assert moved.mean() > 0.8
    assert np.array_equal(smoothed._bound[smoothed._shift_in], smoothed._bound)
    assert np.array_equal(smoothed._sign[smoothed._shift_in], smoothed._sign)
    assert np.allclose(w["beta"][moved], sol.beta[smoothed._shift_in[moved]])

    x1, theta1 = sol.z[off[1]: off[1] + 7], float(sol.z[off[1] + 7])
    nxt = smoothed.solve(x1, theta1, Q, ETA, w["start"], lam=w["lam"], beta=w["beta"],
                         sensitivities=False, fallback=False)
    assert not nxt.continued and nxt.iterations <= 12
    centre1, mult1 = _centre(smoothed.mpcc, x1, theta1)
    lam1, dual1 = smoothed.multipliers(*mult1)
    ref_sol = smoothed.solve(x1, theta1, Q, ETA, centre1, lam=lam1, dual=dual1, sensitivities=False)
    lay = smoothed.layout
    rows = np.append(lay["x_u0"], lay["x_v0"])
    assert np.allclose(nxt.z[rows], ref_sol.z[rows], atol=[2e-3, 2e-2, 2e-2])
