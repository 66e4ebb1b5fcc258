"""The grip a control period proves (admpcc.grip.verified) and the map's verified values."""

from __future__ import annotations

import numpy as np
import pytest

from admpcc import Sim, SurfaceMap, Track
from admpcc.grip import GripMap, GripSettings
from admpcc.grip.verified import produced_friction
from admpcc.model import VehicleParams
from admpcc.scenarios import load_scenario
from admpcc.tracks import resolve_track


@pytest.mark.parametrize("mu", [0.6, 0.9, 1.2])
def test_a_slide_proves_nearly_the_roads_peak_and_never_more(mu):
    track = Track.from_csv(resolve_track("kart"))
    sim = Sim(track, SurfaceMap(mu, []), x0=track.start_state(0.0, 12.0), theta0=0.0, params=VehicleParams(),
              dt=0.05, half_width=None)
    bounds, prev = [], np.asarray(sim.state)
    for k in range(40):  # full lock one way, then the other: the tyres pass their peak
        info = sim.step([0.4 if k < 10 else -0.4, 0.0])
        x = np.asarray(info["state"])
        bounds.append(produced_friction(prev, x, 0.05))
        prev = x
        if info["crashed"]:
            break
    bounds = np.array(bounds)
    assert np.nanmax(bounds) <= mu and np.nanmax(bounds) > 0.9 * mu


def test_nothing_is_proven_slow_or_from_bad_states():
    x = np.array([0.0, 0.0, 0.0, 2.0, 0.1, 0.2, 0.1])
    assert np.isnan(produced_friction(x, x, 0.05))
    fast = x.copy()
    fast[3] = 10.0
    assert produced_friction(fast, fast, 0.05) == pytest.approx(10.0 * 0.2 / 9.81)  # a steady turn: v r / g
    assert np.isnan(produced_friction(fast, np.full(7, np.nan), 0.05))


def test_the_map_keeps_the_largest_fresh_value_and_forgets_an_old_one(tmp_path):
    m = GripMap(100.0, GripSettings(verified_life_s=10.0, verify_margin=0.0, mu_floor=0.4))
    assert np.all(np.isnan(m.verified())) and np.all(m.known() == 0.4)
    m.verify(0.0, 12.0, 0.8)
    m.verify(1.0, 12.0, 0.6)  # less proves nothing new
    assert m.verified(12.0) == 0.8 and m.known(13.0) == 0.8 and m.known(30.0) == 0.4
    m.verify(2.0, 12.0, 0.3)
    assert m.verified(12.0) == 0.8 and m.known(12.0) == 0.8
    assert np.isnan(m.verified(12.0, time=20.0))  # older than its life
    m.verify(20.0, 12.0, 0.5)
    assert m.verified(12.0, time=20.0) == 0.5
    m.verify(28.0, 12.0, 0.5)  # proven again: it holds a life from then
    assert m.verified(12.0, time=35.0) == 0.5
    again = GripMap.load(m.save(tmp_path / "grip.json"))
    np.testing.assert_array_equal(again.verified(time=20.0), m.verified(time=20.0))
    np.testing.assert_array_equal(again.known(time=20.0), m.known(time=20.0))


@pytest.mark.slow
def test_on_a_race_the_verified_grip_never_exceeds_the_road():
    from admpcc.controllers import make_controller
    from admpcc.race import run_race

    scenario = load_scenario("kart-multi").with_changes({"controller.grip.mode": "map"})
    built = {}

    def factory(track):  # the race's controller, to read its map afterwards
        built["c"] = make_controller("a-mpcc", track, scenario)
        return built["c"]

    summary, _, _, surface, track = run_race(scenario, progress=False, controller_factory=factory)
    assert summary["completed_laps"] == 1
    m = built["c"].grip_map
    cell, verified = m.settings.cell_m, m.verified()
    assert np.sum(np.isfinite(verified)) > 0.5 * m.cells
    for k in np.flatnonzero(np.isfinite(verified)):
        s = np.linspace(k * cell, min((k + 1) * cell, track.length), 50, endpoint=False)
        assert verified[k] <= max(surface.mu_at(float(t)) for t in s)  # a cell across a zone's edge holds both
    inside = [k for k in range(m.cells) for a, b, _ in surface.zones if a <= k * cell and (k + 1) * cell <= b]
    assert inside and np.nanmax(verified[inside]) > 0.3  # the zones were driven on, and proved grip


def _belief(caution="build-up"):
    from admpcc.grip import GripBelief

    settings = GripSettings(caution=caution, mu_floor=0.5, build_up=0.1, verify_margin=0.0)
    return GripBelief(100.0, VehicleParams(), settings, profile_factor=0.85)


def _mu(eta_rows):
    from admpcc.model import effective_peak_friction

    return np.array([effective_peak_friction(e, VehicleParams())[2] for e in eta_rows])


def test_the_build_up_plans_the_floor_unverified_and_a_step_above_the_verified():
    from admpcc.model import eta_from_mu

    belief = _belief()
    belief.map.verify(0.0, 12.0, 0.9)
    belief.map.verify(0.0, 31.0, 0.2)  # less than the floor proves no more than the floor
    plan = belief.stages(eta_from_mu(1.2))
    theta = np.array([12.0, 31.0, 50.0])
    np.testing.assert_allclose(_mu(plan(theta)), [round(1.0 / 0.85, 2), round(0.5 / 0.85, 2), round(0.5 / 0.85, 2)])
    # The car uses at most profile_factor of the plan: never more than verified + the step (to 0.01).
    assert np.all(0.85 * _mu(plan(theta)) <= np.array([0.9 + 0.1, 0.5, 0.5]) + 0.005)
    key = plan.envelope_key
    belief.map.verify(1.0, 50.0, 0.8)
    assert belief.stages(eta_from_mu(1.2)).envelope_key != key  # a new verified value: a new lap envelope
    wet = eta_from_mu(0.55)  # an estimate under every cap stands as it is
    belief.map.verify(1.0, 31.0, 0.6)
    assert belief.stages(wet) is wet or np.allclose(_mu(belief.stages(wet)(theta)), 0.55)


def test_without_caution_the_verified_grip_changes_no_plan():
    from admpcc.model import eta_from_mu

    belief = _belief("none")
    belief.map.verify(0.0, 12.0, 0.3)
    eta = eta_from_mu(1.2)
    assert belief.stages(eta) is eta


def test_a_belief_saved_and_loaded_plans_the_same(tmp_path):
    from admpcc.grip import GripBelief
    from admpcc.model import eta_from_mu

    belief = _belief()
    for k in range(40):  # samples of an identified 0.7 zone, and verified grip along the lap
        belief.map.update(0.05 * k, 40.0 + 0.2 * k, 0.7, 0.95)
        belief.map.verify(0.05 * k, 2.0 * k, 0.3 + 0.02 * k)
    again = GripBelief(100.0, VehicleParams(), belief.map.settings, profile_factor=0.85)
    again.map = GripMap.load(belief.map.save(tmp_path / "grip.json"))
    theta = np.linspace(0.0, 99.9, 400)
    eta = eta_from_mu(1.2)
    np.testing.assert_array_equal(again.stages(eta)(theta), belief.stages(eta)(theta))


@pytest.mark.slow
def test_the_first_lap_on_an_unseen_zone_at_the_floors_grip_completes_with_the_defaults():
    from admpcc.race import run_race

    scenario = load_scenario("kart-multi")
    assert scenario.controller.grip.caution == "build-up"  # what a scenario gets that says nothing
    zones = [{**z.to_dict(), "mu": scenario.controller.grip.mu_floor} for z in scenario.zones]
    scenario = scenario.with_changes({"surface.zones": zones})
    summary, *_ = run_race(scenario, "a-mpcc", progress=False)
    assert summary["outcome"] == "completed", summary["failure_reason"]
