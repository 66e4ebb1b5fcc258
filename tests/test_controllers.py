"""Every controller built from every built-in scenario gets the scenario's settings: the MPCC's
configuration, the MHE's, the grip map's, PaIML's and the friction it plans with."""

from __future__ import annotations

import numpy as np
import pytest

from admpcc import Track
from admpcc.controllers import CONTROLLERS, make_controller
from admpcc.defaults import ETA_GT
from admpcc.model import eta_from_mu
from admpcc.scenarios import BUILTIN_SCENARIOS, load_scenario
from admpcc.tracks import resolve_track
from conftest import find_real_track, real_track

ON_KART = [n for n in BUILTIN_SCENARIOS if load_scenario(n).track == "kart"]
ON_REAL = [n for n in BUILTIN_SCENARIOS if n not in ON_KART]


def _track(scenario):
    path = resolve_track(scenario.track) if scenario.track == "kart" else find_real_track(scenario.track)
    return Track.from_csv(path, scale=scenario.scale)


def _check(name: str, scenario) -> None:
    track = _track(scenario)
    c = scenario.controller
    ctrl = make_controller(name, track, scenario)
    assert ctrl.name == name and ctrl.settings == c and ctrl.deadline_s == c.deadline_s
    assert ctrl.mpcc.config == c.mpcc and ctrl.mpcc.config.dt == scenario.dt
    np.testing.assert_array_equal(ctrl.q, c.mpcc.q)
    if scenario.half_width is not None:
        np.testing.assert_allclose(ctrl.mpcc.ref.w_left, scenario.half_width)
    if name in ("a-mpcc", "ad-mpcc"):
        mhe = ctrl.mhe
        assert mhe.config == c.mhe and (mhe.T, mhe.c, mhe.sigma, mhe.prior) == (c.mhe.T, c.mhe.c, c.mhe.sigma, c.mhe.prior)
        assert (mhe.dt, mhe.substeps) == (c.mpcc.dt, c.mpcc.M)
        assert (ctrl.grip_map is not None) == (c.grip.mode == "map")
        if ctrl.grip_map is not None:
            assert ctrl.grip_map.settings == c.grip
    elif name == "oracle":  # the true surface, not the settings' friction
        assert ctrl.surface.default_mu == scenario.mu
        assert ctrl.surface.zones == [tuple(z) for z in scenario.zones_m(track.length)]
    else:
        want = ETA_GT if c.mu is None else eta_from_mu(c.mu)
        np.testing.assert_array_equal(ctrl.eta, want)
    if name in ("diff-mpcc", "ad-mpcc"):
        assert ctrl.weights.period == c.paiml.q_period


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ON_KART)
@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_every_controller_gets_the_kart_scenarios_settings(name, scenario):
    _check(name, load_scenario(scenario))


@pytest.mark.slow
@pytest.mark.needs_track
@pytest.mark.parametrize("scenario", ON_REAL)
@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_every_controller_gets_the_paper_scenarios_settings(name, scenario):
    real_track("Oschersleben")
    _check(name, load_scenario(scenario))


def test_settings_that_are_not_the_defaults_reach_the_controller():
    s = load_scenario("kart-multi").with_changes({
        "controller.mpcc.q": [2.0, 800.0, 300.0], "controller.mpcc.profile_factor": 0.8,
        "controller.mhe.T": 7, "controller.mhe.prior": "map", "controller.grip.margin": 2.0,
        "controller.grip.cell_m": 4.0, "controller.paiml.q_period": 3, "controller.mu": 0.9})
    for name in CONTROLLERS:
        _check(name, s)
    none = s.with_changes({"controller.grip.mode": "none", "controller.mhe.prior": "identified"})
    assert make_controller("a-mpcc", _track(none), none).grip_map is None


def test_the_step_deadline_is_a_share_of_the_period_or_the_scenarios():
    from admpcc.defaults import DEADLINE_SHARE

    s = load_scenario("quick")
    assert s.controller.deadline_s == pytest.approx(DEADLINE_SHARE * s.dt)
    assert load_scenario("quick").with_changes({"dt": 0.04}).controller.deadline_s == pytest.approx(DEADLINE_SHARE * 0.04)
    fast = s.with_changes({"controller.deadline_ms": 12.5})
    assert make_controller("mpcc", _track(fast), fast).deadline_s == 0.0125


def test_late_steps_apply_the_previous_plan_and_are_counted(tmp_path):
    from admpcc.race import run_race
    from admpcc.runlog import read_log

    s = load_scenario("quick").with_changes({"controller.deadline_ms": 1e-3, "laps": 1})
    summary, rec, *_ = run_race(s, "mpcc", progress=False, log_path=tmp_path / "run.mcap")
    assert summary["late_steps"] == summary["steps"] > 0 and summary["deadline_ms"] == pytest.approx(1e-3)
    assert all(r["action"].late for r in rec.rows)
    assert read_log(tmp_path / "run.mcap").steps["timing.late"].all()
