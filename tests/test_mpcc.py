"""MPCC: reference path, solve contract, warm start, failure fallback and closed loops.

The plant here is the CasADi model with 10 RK4 sub-steps per period (the Rust simulator's
default), so that these tests exercise the controller alone. IPOPT runs uncompiled to keep a cold
run of this file short; FATROP runs compiled (the library is cached after the first run).
"""

import ctypes
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from conftest import real_track
from scipy.interpolate import CubicSpline

from admpcc.model import ReferencePath, eta_from_mu
from admpcc.model.envelope import braking_speed
from admpcc.model.twin import build_model
from admpcc.mpcc import MPCC, MPCCConfig
from admpcc.mpcc.formulation import NW, NZ

ETA = eta_from_mu(1.2)
REPO = Path(__file__).resolve().parents[1]


def stadium_export(straight=150.0, radius=40.0, half_width=4.0, ds=0.25):
    """Two straights joined by half circles (about 551 m), counter-clockwise from the origin."""
    arc = np.pi * radius
    length = 2 * straight + 2 * arc
    n = int(round(length / ds))
    s = np.arange(n) * length / n
    # Heading as a function of arc length; positions follow by exact integration per piece.
    phi = np.interp(s, [0, straight, straight + arc, 2 * straight + arc, length],
                    [0, 0, np.pi, np.pi, 2 * np.pi])
    kappa = np.where((s > straight) & (s < straight + arc), 1 / radius, 0.0)
    kappa += np.where(s > 2 * straight + arc, 1 / radius, 0.0)
    x = np.where(s <= straight, s, 0.0)
    y = np.zeros(n)
    on_arc1 = (s > straight) & (s <= straight + arc)
    x[on_arc1] = straight + radius * np.sin(phi[on_arc1])
    y[on_arc1] = radius * (1 - np.cos(phi[on_arc1]))
    back = (s > straight + arc) & (s <= 2 * straight + arc)
    x[back] = straight - (s[back] - straight - arc)
    y[back] = 2 * radius
    on_arc2 = s > 2 * straight + arc
    x[on_arc2] = radius * np.sin(phi[on_arc2])
    y[on_arc2] = radius * (1 - np.cos(phi[on_arc2]))
    w = np.full(n, half_width)
    return {"theta": s, "x": x, "y": y, "dx": np.cos(phi), "dy": np.sin(phi),
            "ddx": -kappa * np.sin(phi), "ddy": kappa * np.cos(phi), "phi": phi, "kappa": kappa,
            "w_left": w, "w_right": w, "length": length}


def csv_export(path, scale=0.25, half_width=4.0, ds=0.25):
    """A quick periodic cubic spline of a centre-line CSV, re-sampled by arc length (test only:
    the Rust ``Track.export`` is the real source of these arrays)."""
    pts = np.loadtxt(path, delimiter=",", comments="#")[:, :2] * scale
    pts = np.vstack([pts, pts[:1]])
    chord = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    spline = CubicSpline(chord, pts, bc_type="periodic")
    fine = np.linspace(0, chord[-1], 20 * len(chord))
    speed = np.linalg.norm(spline(fine, 1), axis=1)
    arc = np.concatenate([[0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(fine))])
    length = arc[-1]
    s = np.arange(int(round(length / ds))) * length / int(round(length / ds))
    u = np.interp(s, arc, fine)
    d1, d2 = spline(u, 1), spline(u, 2)
    v = np.linalg.norm(d1, axis=1)[:, None]
    t = d1 / v
    dd = (d2 - np.sum(t * d2, axis=1)[:, None] * t) / v**2
    p, w = spline(u), np.full(s.size, half_width)
    return {"theta": s, "x": p[:, 0], "y": p[:, 1], "dx": t[:, 0], "dy": t[:, 1],
            "ddx": dd[:, 0], "ddy": dd[:, 1], "phi": np.unwrap(np.arctan2(t[:, 1], t[:, 0])),
            "w_left": w, "w_right": w, "length": length}


PLANT = build_model(M=10)


def closed_loop(mpcc, ref, theta0, vx0, steps, half_width=4.0, laps_to_go=None):
    """Run up to ``steps`` periods; returns laps, crash flag, the speeds and the solve results."""
    x0, y0, phi0 = ref.pose(theta0)
    x, theta = np.array([x0, y0, phi0, vx0, 0, 0, 0]), theta0
    mpcc.reset(x, theta)
    laps, speeds, results = 0, [], []
    for _ in range(steps):
        res = mpcc.solve(x, theta, eta=ETA)
        results.append(res)
        x = PLANT.step(x, res.u0, ETA).full().ravel()
        new_theta = ref.project(x[0], x[1], theta)
        laps += new_theta < theta - ref.length / 2
        theta = new_theta
        xc, yc, cphi, sphi, _, _ = ref.evaluate(theta)
        speeds.append(x[3])
        if laps == laps_to_go:
            break
        if abs(cphi * (x[1] - yc) - sphi * (x[0] - xc)) > half_width:
            return {"laps": laps, "crashed": True, "speeds": speeds, "results": results}
    return {"laps": laps, "crashed": False, "speeds": speeds, "results": results}


@pytest.fixture(scope="module")
def stadium():
    return ReferencePath.from_export(stadium_export())


@pytest.fixture(scope="module")
def fatrop(stadium):
    return MPCC(stadium)


def test_reference_path_interpolates_and_projects(stadium):
    ref = stadium
    theta = 150 + 0.5 * np.pi * 40 + 0.1  # a quarter into the first half circle, off-grid
    xc, yc, cphi, sphi, wl, wr = ref.evaluate(np.array([theta, theta + ref.length]))
    ang = (theta - 150) / 40
    np.testing.assert_allclose(xc, 150 + 40 * np.sin(ang), atol=1e-6)
    np.testing.assert_allclose(yc, 40 * (1 - np.cos(ang)), atol=1e-6)
    np.testing.assert_allclose(np.arctan2(sphi, cphi), ang, atol=1e-5)
    np.testing.assert_allclose([wl, wr], 4.0)
    # A point 2 m to the left of the line projects back onto it, from a guess 3 m behind.
    px, py = xc[0] - 2 * sphi[0], yc[0] + 2 * cphi[0]
    assert ref.project(px, py, theta - 3) == pytest.approx(theta, abs=1e-6)
    assert ref.project(ref.x[0], ref.y[0], ref.length - 2) == pytest.approx(0, abs=1e-6)
    # Vectorised refinement keeps the lap count: theta + L stays theta + L.
    refined = ref.refine([px, px], [py, py], [theta - 1.5, theta + ref.length + 1.5])
    np.testing.assert_allclose(refined, [theta, theta + ref.length], atol=1e-6)
    narrow = ReferencePath.from_export(stadium_export(), half_width=2.5)
    np.testing.assert_allclose(narrow.evaluate(10.0)[4:], 2.5)


def test_stage_rows_are_evaluate_and_sample_in_one_call(stadium):
    theta = np.array([-3.0, 0.0, 151.7, stadium.length - 1e-9, 2 * stadium.length + 5.5])
    kappa = stadium.dx * stadium.ddy - stadium.dy * stadium.ddx
    rows = stadium.stage_rows(theta, kappa, stadium.w_left)
    assert rows.shape == (theta.size, 9)
    np.testing.assert_array_equal(rows[:, [0, 1, 2, 3, 5, 6]], np.column_stack(stadium.evaluate(theta)))
    np.testing.assert_array_equal(rows[:, 4], theta)
    np.testing.assert_array_equal(rows[:, 7], stadium.sample(kappa, theta))
    np.testing.assert_array_equal(rows[:, 8], stadium.sample(stadium.w_left, theta))
    with pytest.raises(ValueError, match="grid 0 has 3 values"):
        stadium.stage_rows(theta, np.ones(3))


def test_braking_speed_profile(stadium):
    v = braking_speed(stadium, a_lat=8.0, a_brake=3.0, v_cap=50.0)
    arc_mid = np.searchsorted(stadium.theta, 150 + 20 * np.pi)
    assert v[arc_mid] == pytest.approx(np.sqrt(8.0 * 40), rel=1e-6)
    before = np.searchsorted(stadium.theta, 100.0)
    assert v[before] == pytest.approx(np.sqrt(8.0 * 40 + 2 * 3.0 * 50), rel=1e-3)
    assert v.max() <= 50.0


@pytest.mark.parametrize("solver", ["fatrop", "ipopt"])
def test_stage_derivatives_equal_casadis_own(stadium, fatrop, solver):
    """The compiled per-stage Jacobian and Hessian the solvers evaluate are CasADi's exact
    derivatives of the whole NLP, at a perturbed plan with random multipliers."""
    mpcc = fatrop if solver == "fatrop" else MPCC(stadium, MPCCConfig(solver=solver))
    reference = MPCC(stadium, MPCCConfig(solver=solver, compiled=False))
    rng = np.random.default_rng(3)
    x0 = np.array([0.0, 0.3, 0.02, 14.0, 0.4, 0.1, 0.03])
    mpcc.reset(x0, 0.0)
    plan = mpcc.plan_vector() + 0.05 * rng.standard_normal(mpcc.plan_vector().size)
    p = mpcc.parameters(x0, 0.0, (2.0, 800.0, 300.0), eta_from_mu(0.9), plan)
    lam = rng.standard_normal(reference.nlp()["lbg"].size)
    for name, args in (("nlp_jac_g", (plan, p)), ("nlp_hess_l", (plan, p, 0.7, lam))):
        ours, theirs = (m.nlp()[name].call(list(args)) for m in (mpcc, reference))
        for a, b in zip(ours, theirs):
            a, b = np.asarray(a.full()), np.asarray(b.full())
            assert np.max(np.abs(a - b)) <= 1e-10 * max(1.0, np.max(np.abs(b)))


def _entry(lib, name: str, args, outs) -> None:
    """CasADi's entry point ``name`` of ``lib`` called as a solver calls it: ``args`` and ``outs``
    arrays or ``None`` (not wanted), work arrays of the sizes ``name_work`` asks for."""
    sizes = [ctypes.c_longlong() for _ in range(4)]
    assert getattr(lib, f"{name}_work")(*map(ctypes.byref, sizes)) == 0
    n_arg, n_res, n_iw, n_w = (max(s.value, 4) for s in sizes)
    arg = (ctypes.c_void_p * n_arg)(*[None if a is None else a.ctypes.data for a in args])
    res = (ctypes.c_void_p * n_res)(*[None if o is None else o.ctypes.data for o in outs])
    iw, w = np.zeros(n_iw, dtype=np.int64), np.zeros(n_w)
    assert getattr(lib, name)(arg, res, ctypes.c_void_p(iw.ctypes.data), ctypes.c_void_p(w.ctypes.data), 0) == 0


@pytest.mark.parametrize("solver", ["fatrop", "ipopt"])
def test_lanes_give_the_uncompiled_derivatives(stadium, fatrop, solver):
    """The library's lanes_g, lanes_jac_g and lanes_hess_l (admpcc.mpcc.lanes: several stages
    per vector instruction) give the uncompiled NLP's rows and CasADi's derivatives of them, the
    Lagrangian's gradient included, at a perturbed plan with random multipliers; so do its entry
    points nlp_g, nlp_jac_g and nlp_hess_l (which run them for the solvers) called with the
    outputs each solver wants, and an output not wanted changes none of the others."""
    mpcc = fatrop if solver == "fatrop" else MPCC(stadium, MPCCConfig(solver=solver))
    reference = MPCC(stadium, MPCCConfig(solver=solver, compiled=False)).nlp()
    nlp = mpcc.nlp()
    rng = np.random.default_rng(4)
    x0 = np.array([0.0, 0.3, 0.02, 14.0, 0.4, 0.1, 0.03])
    mpcc.reset(x0, 0.0)
    plan = mpcc.plan_vector() + 0.05 * rng.standard_normal(mpcc.plan_vector().size)
    p = np.asarray(mpcc.parameters(x0, 0.0, (2.0, 800.0, 300.0), eta_from_mu(0.9), plan), dtype=float)
    lam = rng.standard_normal(nlp["lbg"].size)
    lib = ctypes.CDLL(nlp["library"])
    sizes = np.zeros(5, dtype=np.int64)
    assert lib.lanes_sizes(ctypes.c_void_p(sizes.ctypes.data)) == 0
    assert list(sizes[:3]) == [plan.size, p.size, lam.size]
    g, jac, hess = (np.zeros(n) for n in sizes[2:])
    grad = np.zeros(plan.size)
    ptr = [ctypes.c_void_p(a.ctypes.data) for a in (plan, p, g, jac, lam, grad, hess)]
    assert lib.lanes_jac_g(*ptr[:4]) == 0
    assert lib.lanes_hess_l(ptr[0], ptr[1], ctypes.c_double(0.7), *ptr[4:]) == 0
    rows, rows1 = np.zeros_like(g), np.zeros_like(g)
    assert lib.lanes_g(ptr[0], ptr[1], ctypes.c_void_p(rows.ctypes.data)) == 0
    g0, jac0 = (np.asarray(a.full()) for a in reference["nlp_jac_g"](plan, p))
    hess0 = np.asarray(reference["nlp_hess_l"].call([plan, p, 0.7, lam])[-1].full())
    grad_f = np.asarray(reference["nlp_grad_f"].call([plan, p])[-1].full()).ravel()
    grad0 = 0.7 * grad_f + jac0.T @ lam

    def dense(fn, values):  # the compiled pattern's nonzeros as a matrix
        return np.asarray(ca.DM(fn.sparsity_out(fn.n_out() - 1), values).full())

    for ours, theirs in ((g, g0.ravel()), (rows, g0.ravel()), (dense(nlp["nlp_jac_g"], jac), jac0),
                         (dense(nlp["nlp_hess_l"], hess), hess0), (grad, grad0)):
        assert np.max(np.abs(ours - theirs)) <= 1e-10 * max(1.0, np.max(np.abs(theirs)))
    # IPOPT wants the Jacobian without g; FATROP the Hessian with the gradient, IPOPT without.
    jac1, grad1, hess1 = np.zeros_like(jac), np.zeros_like(grad), np.zeros_like(hess)
    _entry(lib, "nlp_jac_g", [plan, p], [None, jac1])
    _entry(lib, "nlp_g", [plan, p], [rows1])
    _entry(lib, "nlp_hess_l", [plan, p, np.array([0.7]), lam], [grad1, hess1] if solver == "fatrop" else [hess1])
    assert np.array_equal(jac1, jac) and np.array_equal(hess1, hess) and np.array_equal(rows1, rows)
    assert np.array_equal(grad1, grad if solver == "fatrop" else 0 * grad)
    hess2 = np.zeros_like(hess)
    assert lib.lanes_hess_l(ptr[0], ptr[1], ctypes.c_double(0.7), ptr[4], None, ctypes.c_void_p(hess2.ctypes.data)) == 0
    assert np.array_equal(hess2, hess)


@pytest.mark.parametrize("solver", ["fatrop", "ipopt"])
def test_solve_returns_finite_input_within_bounds(stadium, fatrop, solver):
    ipopt = MPCCConfig(solver="ipopt", compiled=False)
    mpcc = fatrop if solver == "fatrop" else MPCC(stadium, ipopt)
    x0, y0, phi0 = stadium.pose(155.0)  # 5 m into the first half circle
    mpcc.reset([x0, y0, phi0, 12.0, 0, 0, 0], 155.0)
    res = mpcc.solve([x0, y0, phi0, 12.0, 0, 0, 0], 155.0, eta=ETA)
    assert res.success and res.failures == 0
    assert np.all(np.isfinite(res.u0)) and res.u0.shape == (2,)
    assert abs(res.u0[0]) <= 0.4 + 1e-9 and abs(res.u0[1]) <= 3.5 * mpcc.params.m + 1e-6
    assert res.x_pred.shape == (21, 7) and res.theta_pred.shape == (21,)
    assert res.ref_xy.shape == (21, 2)
    assert np.all(np.diff(res.theta_pred) >= -1e-9) and res.theta_pred[0] == 155.0
    assert np.all(np.abs(res.x_pred[:, 6]) <= 0.4189 + 1e-6)
    assert res.x_pred[-1, 5] > 0.05  # turning into the left half circle
    assert res.solve_time_s > 0 and res.iterations > 0


def test_solve_below_the_minimum_speed_stays_feasible(stadium, fatrop):
    x0, y0, phi0 = stadium.pose(10.0)
    x = np.array([x0, y0, phi0, 0.8, 0, 0, 0])
    fatrop.reset(x, 10.0)
    res = fatrop.solve(x, 10.0, eta=ETA)
    assert res.success and res.u0[1] > 0 and np.all(res.x_pred[:, 3] >= 2.0 - 1e-6)


def test_failure_falls_back_to_the_shifted_plan(stadium, fatrop):
    x0, y0, phi0 = stadium.pose(20.0)
    x = np.array([x0, y0, phi0, 12.0, 0, 0, 0])
    fatrop.reset(x, 20.0)
    first = fatrop.solve(x, 20.0, eta=ETA)
    x1 = PLANT.step(x, first.u0, ETA).full().ravel()
    theta1 = stadium.project(x1[0], x1[1], 20.0)
    bad = fatrop.solve(x1, theta1, eta=np.full(7, np.nan))
    assert not bad.success and bad.failures == 1
    assert np.all(np.isfinite(bad.u0)) and np.all(np.isfinite(bad.x_pred))
    np.testing.assert_allclose(bad.x_pred[0], x1)
    np.testing.assert_allclose(bad.x_pred[1:-1], first.x_pred[2:])
    np.testing.assert_allclose(np.diff(bad.theta_pred[:-1]), np.diff(first.theta_pred[1:]))
    assert bad.theta_pred[0] == theta1
    good = fatrop.solve(x1, theta1, eta=ETA)
    assert good.success and good.failures == 1


def test_after_a_horizon_of_failures_the_plan_starts_again_from_the_car(stadium, fatrop):
    x0, y0, phi0 = stadium.pose(20.0)
    x = np.array([x0, y0, phi0, 12.0, 0, 0, 0])
    fatrop.reset(x, 20.0)
    assert fatrop.solve(x, 20.0, eta=ETA).success
    n = fatrop.config.T_h
    for _ in range(n):
        assert not fatrop.solve(x, 20.0, eta=np.full(7, np.nan)).success
    recovered = fatrop.solve(x, 20.0, eta=ETA)
    assert recovered.success and recovered.failures == n  # the count of the race is kept
    guess = fatrop._args["x0"].copy()
    fatrop.reset(x, 20.0)
    fatrop.solve(x, 20.0, eta=ETA)
    np.testing.assert_array_equal(guess, fatrop._args["x0"])  # the guess of a fresh start


def test_iteration_limit_counts_failures_and_never_returns_nan(stadium):
    # An iterate that breaks the constraint rows (here: by more than 1e-12) is no plan.
    mpcc = MPCC(stadium, MPCCConfig(max_iter=1, accept_violation=1e-12))
    x0, y0, phi0 = stadium.pose(0.0)
    x = np.array([x0, y0, phi0, 10.0, 0, 0, 0])
    mpcc.reset(x, 0.0)
    for k in range(3):
        res = mpcc.solve(x, 0.5 * k, eta=ETA)
        assert not res.success and not res.capped and res.failures == k + 1 and np.all(np.isfinite(res.u0))
    assert mpcc.capped == 0


def test_a_solve_stopped_at_its_limit_uses_an_iterate_that_holds_the_rows(stadium):
    mpcc = MPCC(stadium, MPCCConfig(max_iter=2, accept_violation=1e9))
    x0, y0, phi0 = stadium.pose(0.0)
    x = np.array([x0, y0, phi0, 10.0, 0, 0, 0])
    mpcc.reset(x, 0.0)
    shifted = mpcc.plan_vector()
    res = mpcc.solve(x, 0.0, eta=ETA)
    assert res.capped and res.success and res.failures == 0 and mpcc.capped == 1
    assert res.iterations >= 2
    np.testing.assert_array_equal(mpcc.plan_vector(), mpcc._res["x"])  # the solver's iterate, not the guess
    assert not np.allclose(mpcc.plan_vector(), shifted)
    assert mpcc.plan_multipliers() is None  # no optimum: no sensitivities from it
    converged = MPCC(stadium, MPCCConfig())
    converged.reset(x, 0.0)
    done = converged.solve(x, 0.0, eta=ETA)
    assert done.success and not done.capped and converged.capped == 0


def test_warm_start_is_the_previous_plan_shifted_by_one_stage(stadium, fatrop):
    loop = closed_loop(fatrop, stadium, 120.0, 12.0, 30)
    assert not loop["crashed"]
    last = loop["results"][-1]
    x, theta = last.x_pred[1] + 0.01, last.theta_pred[1] + 0.02  # the plant is not the model
    fatrop.solve(x, theta, eta=ETA)
    n = fatrop.config.T_h
    guess = fatrop._args["x0"].copy()  # what the solver was handed
    z = np.vstack([guess[: n * (NZ + NW)].reshape(n, NZ + NW)[:, :NZ], guess[n * (NZ + NW):][:NZ]])
    np.testing.assert_allclose(z[0, :7], x)
    np.testing.assert_allclose(z[1:n, :7], last.x_pred[2:])
    np.testing.assert_allclose(z[1:n, 7] - theta, last.theta_pred[2:] - last.theta_pred[1])


def test_closed_loop_on_the_stadium_crosses_the_lap_line(stadium, fatrop):
    loop = closed_loop(fatrop, stadium, stadium.length - 60.0, 10.0, 300)
    assert not loop["crashed"] and loop["laps"] == 1
    assert loop["results"][-1].failures == 0
    assert np.mean(loop["speeds"]) > 12.0


def _oschersleben():
    return real_track("Oschersleben")


@pytest.mark.slow
@pytest.mark.needs_track
def test_completes_a_lap_of_oschersleben_quarter_scale():
    """The paper scenario (SPEC §6): x 0.25, half width 4 m, mu 1.2, vx0 = 10 m/s."""
    ref = ReferencePath.from_export(csv_export(_oschersleben()))
    loop = closed_loop(MPCC(ref), ref, 0.0, 10.0, int(100 / 0.05), laps_to_go=1)
    assert not loop["crashed"] and loop["laps"] == 1
    assert loop["results"][-1].failures <= 2


def test_eta_per_stage_equal_gives_the_same_plan_and_wet_stages_ahead_slow_it(stadium, fatrop):
    x0, y0, phi0 = stadium.pose(130.0)  # on the straight, 20 m before the half circle
    x = [x0, y0, phi0, 18.0, 0, 0, 0]
    wet = eta_from_mu(0.5)
    plans = []
    for eta in (ETA, lambda theta: np.tile(ETA, (np.size(theta), 1)),
                lambda theta: np.where((np.asarray(theta) > 138.0)[:, None], wet, ETA)):
        fatrop.reset(x, 130.0)
        for _ in range(3):
            res = fatrop.solve(x, 130.0, eta=eta)
        assert res.success
        plans.append(res)
    assert np.allclose(plans[0].x_pred, plans[1].x_pred, rtol=0, atol=1e-9)
    assert np.allclose(plans[0].u0, plans[1].u0, rtol=0, atol=1e-9)
    # the corner ahead is wet: the plan brakes for it (while the dry plan keeps accelerating)
    assert plans[2].x_pred[-1, 3] < plans[0].x_pred[-1, 3] - 2.0


def test_a_plan_past_its_deadline_is_not_used(stadium, fatrop):
    x0, y0, phi0 = stadium.pose(10.0)
    x = np.array([x0, y0, phi0, 10.0, 0.0, 0.0, 0.0])
    fatrop.reset(x, 10.0)
    first = fatrop.solve(x, 10.0)
    assert first.success and not first.late
    planned = fatrop.plan_vector()
    failures = fatrop.failures
    import time

    late = fatrop.solve(x, 10.0, deadline=time.perf_counter() - 1.0)  # passed before the solve
    assert late.late and late.success and fatrop.late == 1 and fatrop.failures == failures
    # The shifted previous plan is applied (from the measured state on): the old plan one stage on.
    np.testing.assert_allclose(late.x_pred[1:-1, :2], first.x_pred[2:, :2], atol=1e-9)
    assert not np.array_equal(fatrop.plan_vector(), planned)
    on_time = fatrop.solve(x, 10.0, deadline=time.perf_counter() + 10.0)
    assert not on_time.late and fatrop.late == 1
