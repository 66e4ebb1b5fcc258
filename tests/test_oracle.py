"""The oracle reference: the MPCC told the true surface plans each stage with the plant's grip."""

from __future__ import annotations

import numpy as np

from admpcc import SurfaceMap, Track
from admpcc.controllers import make_controller
from admpcc.controllers.oracle import SurfaceEta
from admpcc.model import VehicleParams, effective_peak_friction, eta_from_mu
from admpcc.scenarios import load_scenario
from admpcc.tracks import resolve_track

ZONES = [(10.0, 20.0, 0.6), (50.0, 80.0, 0.9)]


def test_its_surface_is_the_plants():
    surface, plant = SurfaceEta(1.2, ZONES), SurfaceMap(1.2, ZONES)
    theta = np.linspace(0.0, 100.0, 2001)  # every zone edge on the grid
    np.testing.assert_array_equal(surface.mu(theta), [plant.mu_at(t) for t in theta])
    np.testing.assert_array_equal(surface(np.array([15.0, 30.0, 79.9])),
                                  [eta_from_mu(0.6), eta_from_mu(1.2), eta_from_mu(0.9)])


def test_it_is_built_from_the_scenarios_surface_and_plans_every_stage_with_it():
    scenario = load_scenario("kart-multi")
    track = Track.from_csv(resolve_track(scenario.track), scale=scenario.scale)
    oracle = make_controller("oracle", track, scenario)
    assert oracle.name == "oracle" and oracle.surface.default_mu == scenario.mu
    assert oracle.surface.zones == [tuple(z) for z in scenario.zones_m(track.length)]
    start, end, mu = oracle.surface.zones[0]
    x0 = track.start_state(start - 5.0, 8.0)
    mpcc = oracle.mpcc
    mpcc.reset(x0, start - 5.0)
    guess = mpcc.plan_vector()
    p = mpcc.parameters(x0, start - 5.0, oracle.q, oracle.surface, guess)
    layout = mpcc.nlp()["layout"]
    stages = p[layout["p_eta"]].reshape(-1, 7)
    theta = guess[layout["x_theta"]]
    inside = (theta > start + 0.5) & (theta < end - 0.5)
    assert inside.any() and (~inside).any()
    np.testing.assert_array_equal(stages[inside], np.tile(eta_from_mu(mu), (inside.sum(), 1)))


def test_a_race_of_the_oracle_reports_the_true_grip_it_used():
    from admpcc.race import run_race

    summary, recorder, *_ = run_race(load_scenario("kart-multi"), "oracle", progress=False)
    assert summary["outcome"] == "completed" and summary["controller"] == "oracle"
    params = VehicleParams()
    used = np.array([effective_peak_friction(r["action"].eta, params)[2] for r in recorder.rows])
    true = np.array([r["mu_true"] for r in recorder.rows])
    # The plant's friction is where the car ends the step, the plan's where it began it: they differ
    # only on the steps that cross a zone's edge.
    assert np.mean(np.isclose(used, true)) > 0.97 and np.any(true < 1.0)


def _appearing_zone():
    """Two laps of the kart track, dry, with a 0.6 zone from lap 2 on."""
    return load_scenario("quick").with_changes({
        "laps": 2, "surface.zones": [],
        "surface.changes": [{"lap": 2, "zones": [{"start_m": 200.0, "end_m": 260.0, "mu": 0.6}]}]})


def test_a_zone_that_appears_on_lap_two_is_the_plants_and_the_oracles_from_then_on():
    from admpcc.race import run_race

    scenario = _appearing_zone()
    assert scenario.surface_on_lap(1, 900.0) == (1.2, ())
    assert scenario.surface_on_lap(2, 900.0) == (1.2, ((200.0, 260.0, 0.6),))
    summary, recorder, *_ = run_race(scenario, "oracle", progress=False)
    assert summary["outcome"] == "completed" and summary["surface_changes"][0]["lap"] == 2
    rows = recorder.rows
    theta = np.array([r["info"]["theta"] for r in rows])
    true = np.array([r["mu_true"] for r in rows])
    zone = (theta > 205.0) & (theta < 255.0)
    first = np.cumsum([r["info"]["lap_completed"] for r in rows]) == 0  # rows of the first lap
    assert np.all(true[zone & first] == 1.2) and np.all(true[zone & ~first] == 0.6)
    params = VehicleParams()
    used = np.array([effective_peak_friction(r["action"].eta, params)[2] for r in rows])
    assert np.mean(used[zone & ~first] == 0.6) > 0.9 and np.all(used[zone & first] == 1.2)
