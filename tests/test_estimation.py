"""The MHE of SPEC §4 (``admpcc.estimation``) and the A-MPCC controller that uses it."""

import numpy as np
import pytest

import admpcc
from admpcc.estimation import MHE, MHE_MULTI, MHE_SINGLE, MHEConfig, drive
from admpcc.estimation import identification as mhe_mod

PRIOR_MU = admpcc.effective_peak_friction(admpcc.ETA_GT)[2]


def _rel_err(rows):
    return np.abs(rows[:, 1] / rows[:, 2] - 1.0)


@pytest.mark.parametrize("mu", [0.5, 0.7, 1.0, 1.2, 1.3])
def test_gamma_holds_eta_of_mu(mu):
    m = MHE()
    eta = admpcc.eta_from_mu(mu)
    assert m.in_gamma(eta)
    np.testing.assert_allclose(m.eta_of(m.reduce(eta)), eta, rtol=1e-12)


def test_gamma_covers_the_whole_mu_range_with_margin():
    m = MHE()
    for mu in np.linspace(0.5, 1.3, 81):
        p = m.reduce(admpcc.eta_from_mu(mu))
        assert np.all(p > m.lo) and np.all(p < m.hi)


@pytest.mark.parametrize("mu", mhe_mod.IDENT_MUS)
def test_limit_corner_identifies_peak_friction_within_2s(mu):
    m = MHE(MHEConfig(**MHE_SINGLE))
    rows = drive(lambda t: mu, mhe_mod.ramp_ay(0.9 * mu), m, t_end=3.0)
    # The manoeuvre really loads both axles past 80 % of their peak.
    assert np.all(np.max(rows[:, 3:5], axis=0) > 0.8)
    assert np.all(_rel_err(rows[rows[:, 0] >= 2.0]) <= 0.05)
    d_f, d_r, _ = m.peak_friction
    assert d_f == pytest.approx(mu, rel=0.05) and d_r == pytest.approx(mu, rel=0.05)


def test_friction_step_in_a_limit_corner_is_tracked_within_1s():
    t_step = 2.5
    rows = drive(lambda t: 1.2 if t < t_step else 0.7, mhe_mod.ramp_ay(0.9 * 1.2), MHE(MHEConfig(**MHE_MULTI)), t_end=4.0)
    before = rows[(rows[:, 0] > 1.0) & (rows[:, 0] < t_step)]
    assert np.all(np.max(before[:, 3:5], axis=0) > 0.8)
    assert np.all(_rel_err(rows[rows[:, 0] >= t_step + 1.0]) <= 0.10)


@pytest.mark.parametrize("settings", [MHE_SINGLE, MHE_MULTI], ids=["single", "multi"])
@pytest.mark.parametrize("case", ["straight", "gentle"])
def test_prior_holds_where_the_data_carry_no_friction_information(settings, case):
    if case == "straight":
        rows = drive(lambda t: 0.7, lambda t: 0.5 * np.sin(4.0 * t), MHE(MHEConfig(**settings)), t_end=3.0,
                     accel_of_t=lambda t: 2.0 if t < 1.5 else -2.0)
    else:
        rows = drive(lambda t: 0.7, mhe_mod.ramp_ay(mhe_mod.GENTLE_AY_G), MHE(MHEConfig(**settings)), t_end=3.0)
    assert np.max(np.abs(rows[:, 1] / PRIOR_MU - 1.0)) <= 0.02


def _surge_with_other_drive_gain(ca_true=0.8, n=40):
    """States and applied inputs on a straight with a drive force that flips sign every period."""
    track = mhe_mod.open_ground()
    sim = admpcc.Sim(track, None, x0=track.start_state(0.0, 15.0), theta0=0.0, half_width=1e9)
    eta = admpcc.eta_from_mu(1.2)
    eta[6] = ca_true
    sim.set_eta(eta)
    states, applied = [sim.state], []
    for k in range(n):
        info = sim.step([0.05 * (-1) ** k, 3000.0 * (-1) ** k])
        states.append(info["state"])
        applied.append(info["applied"])
    return states, applied


def test_each_increment_is_paired_with_the_input_applied_over_it():
    states, applied = _surge_with_other_drive_gain()
    right, wrong = MHE(MHEConfig(**MHE_SINGLE)), MHE(MHEConfig(**MHE_SINGLE))
    right.update(states[0], np.zeros(2))
    wrong.update(states[0], np.zeros(2))
    for k in range(1, len(states)):
        right.update(states[k], applied[k - 1])  # u_{k-1}: applied between x_{k-1} and x_k
        nxt = applied[k] if k < len(applied) else applied[-1]
        wrong.update(states[k], nxt)  # the authors' off-by-one: the input that follows x_k
    assert right.eta[6] == pytest.approx(0.8, rel=0.01)
    assert abs(wrong.eta[6] / 0.8 - 1.0) > 0.2


def test_window_pairs_are_consistent_with_the_model():
    states, applied = _surge_with_other_drive_gain(n=12)
    m = MHE(MHEConfig(T=5))
    m.update(states[0], np.zeros(2))
    for k in range(1, len(states)):
        m.update(states[k], applied[k - 1])
    assert len(m._window) == 4
    eta = admpcc.eta_from_mu(1.2)
    eta[6] = 0.8
    for _, x, u, x_next in m._window:
        np.testing.assert_allclose(admpcc._sim.rk4_step(x, u, eta, 0.05, 10), x_next, atol=1e-9)


@pytest.mark.parametrize("iters", [1, 2, 5])
def test_iteration_budget_bounds_the_core_calls(monkeypatch, iters):
    calls = []
    real = admpcc._sim.step_jacobians

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(mhe_mod._sim, "step_jacobians", counting)
    m = MHE(MHEConfig(**MHE_SINGLE, iters=iters))
    track = mhe_mod.open_ground()
    sim = admpcc.Sim(track, None, x0=track.start_state(0.0, 15.0), theta0=0.0, half_width=1e9)
    sim.set_eta(admpcc.eta_from_mu(0.6))
    x, u = sim.state, np.zeros(2)
    for k in range(30):
        before = len(calls)
        m.update(x, u)
        assert len(calls) - before <= iters
        assert m.last_iterations <= iters
        info = sim.step([0.4 if k < 8 else 0.0, 0.0])
        x, u = info["state"], info["applied"]


def test_first_update_and_reset_return_the_prior():
    states, applied = _surge_with_other_drive_gain(n=6)
    m = MHE()
    np.testing.assert_array_equal(m.update(states[0], np.zeros(2)), m.eta_of(m.p_gt))
    for k in range(1, len(states)):
        m.update(states[k], applied[k - 1])
    assert m.eta[6] != pytest.approx(admpcc.ETA_GT[6])
    m.reset()
    np.testing.assert_allclose(m.eta, admpcc.ETA_GT, rtol=1e-12)
    assert m.effective_mu == pytest.approx(1.2)


def test_non_finite_measurements_never_give_nan():
    rows = []
    m = MHE(MHEConfig(**MHE_MULTI))
    states, applied = _surge_with_other_drive_gain(n=10)
    m.update(states[0], np.zeros(2))
    for k in range(1, len(states)):
        x = states[k].copy()
        u = applied[k - 1].copy()
        if k == 4:
            x[3] = np.nan
        if k == 7:
            u[1] = np.inf
        rows.append(m.update(x, u))
    assert np.all(np.isfinite(rows))
    assert all(m.in_gamma(eta) for eta in rows)


def test_a_broken_sample_leaves_a_gap_not_a_shift_of_the_weights():
    states, applied = _surge_with_other_drive_gain(n=9)
    m = MHE(MHEConfig(T=5))
    m.update(states[0], np.zeros(2))
    for k in range(1, len(states)):
        m.update(states[k] * (np.nan if k == 7 else 1.0), applied[k - 1])
    # k = 9: transitions i -> i + 1 with tau = 9 - i <= 4; 6 -> 7 and 7 -> 8 touch the NaN state.
    assert [t[0] for t in m._window] == [5, 8]


def test_core_failure_keeps_the_last_estimate(monkeypatch):
    m = MHE(MHEConfig(**MHE_MULTI))
    states, applied = _surge_with_other_drive_gain(n=6)
    m.update(states[0], np.zeros(2))
    for k in range(1, 4):
        m.update(states[k], applied[k - 1])
    last = m.eta.copy()

    def nan_jacobians(x, u, eta, dt, substeps, params=None):
        n = len(x)
        return (np.full((n, 7), np.nan), np.zeros((n, 7, 7)), np.zeros((n, 7, 2)), np.full((n, 7, 7), np.nan))

    monkeypatch.setattr(mhe_mod._sim, "step_jacobians", nan_jacobians)
    np.testing.assert_array_equal(m.update(states[4], applied[3]), last)

    def raising(*args, **kwargs):
        raise ValueError("boom")

    monkeypatch.setattr(mhe_mod._sim, "step_jacobians", raising)
    np.testing.assert_array_equal(m.update(states[5], applied[4]), last)


def test_check_report_passes():
    r = mhe_mod.check()
    assert r["passed"], [c for c in r["cases"] if not c["pass"]]
    assert r["ident_max_rel_err"] <= 0.05
    assert r["step_settle_s"] <= 1.0
    assert r["straight_max_drift"] <= 0.02


@pytest.mark.slow
def test_the_default_mhe_settings_pass_every_case_of_the_check():
    from dataclasses import asdict

    default = {k: asdict(MHEConfig())[k] for k in ("T", "c", "sigma")}
    name = next(n for n, s in mhe_mod.MHE_NAMED.items() if s == default)
    r = mhe_mod.check(settings=name)
    assert all(c["settings"] == default for c in r["cases"])
    assert r["passed"], [c for c in r["cases"] if not c["pass"]]
    with pytest.raises(ValueError, match="settings must be"):
        mhe_mod.check(settings="wet")


def test_a_mpcc_controller_feeds_the_mhe_and_solves_with_its_eta(kart):
    from admpcc.controllers import AMPCCController, Observation, make_controller
    from admpcc.scenarios import load_scenario

    # Without the build-up, which plans under the MHE's estimate until the grip is verified.
    sc = load_scenario("kart-multi").with_changes({"controller.grip.caution": "none"})
    ctrl = make_controller("a-mpcc", kart, sc)
    assert isinstance(ctrl, AMPCCController)
    assert (ctrl.mhe.T, ctrl.mhe.c, ctrl.mhe.sigma) == (sc.controller.mhe.T, sc.controller.mhe.c,
                                                        sc.controller.mhe.sigma)
    sim = admpcc.Sim(kart, None, x0=kart.start_state(0.0, sc.vx0), theta0=0.0)
    obs = Observation(0.0, sim.state, sim.theta, sim.progress, 0, np.zeros(2))
    ctrl.reset(obs)
    for _ in range(3):
        action = ctrl.act(obs)
        assert set(action.timings_ms) >= {"mhe", "mpcc", "total"}
        np.testing.assert_array_equal(action.eta, ctrl.mhe.eta)
        assert np.all(np.isfinite(action.u))
        info = sim.step(action.u)
        obs = Observation(sim.time, info["state"], info["theta"], info["progress"], info["laps"],
                          info["applied"])
    assert len(ctrl.mhe._window) == 2
