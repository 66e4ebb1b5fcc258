"""The driving line and the viability envelope (issue 24): the line fits the car and the corridor,
the envelope tightens with the believed friction, and an MPCC plan ends under it before a hairpin."""

from pathlib import Path

import numpy as np
import pytest

from admpcc._sim import Track
from admpcc.model import ReferencePath, VehicleParams, eta_from_mu
from admpcc.model.envelope import speed_envelope, viability_envelope
from admpcc.model.line import drivability, driving_line
from admpcc.mpcc import MPCC, MPCCConfig

HARD = Path(__file__).resolve().parents[1] / "tracks" / "hard.csv"
PARAMS = VehicleParams()
KAPPA_CAR = np.tan(0.4189) / (PARAMS.lf + PARAMS.lr)  # full lock


@pytest.fixture(scope="module")
def hard():
    return ReferencePath.from_export(Track.from_csv(str(HARD)).export(), half_width=4.0)


def test_the_line_stays_in_the_corridor_and_turns_no_tighter_than_the_car(hard):
    line = driving_line(hard)
    kappa_centre = hard.dx * hard.ddy - hard.dy * hard.ddx
    assert np.abs(kappa_centre).max() > 2.5 * KAPPA_CAR  # the 2 m hairpin
    assert np.abs(line["kappa"]).max() < KAPPA_CAR
    assert np.all(np.abs(line["offset"]) <= 4.0 - 0.75 + 1e-3)
    assert np.all(line["path"].w_left > 0) and np.all(line["path"].w_right > 0)
    assert line["s_length"] == pytest.approx(np.sum(line["sigma"]) * hard.ds, rel=1e-3)


def test_the_envelope_on_a_circle_is_the_corner_speed_and_brakes_into_it():
    s = np.arange(0.0, 200.0, 0.5)
    kappa = np.where((s > 100) & (s < 150), 0.1, 0.0)
    v = speed_envelope(s, 200.0, kappa, np.zeros_like(s), 8.0, 2.0, 0.1, 30.0)
    assert v[(s > 101) & (s < 149)] == pytest.approx(np.sqrt(80.0))
    i = np.searchsorted(s, 80.0)  # 20.5 m before the corner's first point: v^2 = 80 + 2 * 2 * 20.5
    assert v[i] == pytest.approx(np.sqrt(162.0))
    rate = speed_envelope(s, 200.0, kappa, np.full_like(s, 0.05), 8.0, 2.0, 0.1, 30.0)
    assert rate.max() <= 2.0 + 1e-9  # a curvature change of 0.05 / m at 0.1 / (m s)


def test_the_envelope_tightens_when_the_believed_friction_drops(hard):
    line = driving_line(hard)
    dry, wet = (viability_envelope(hard, line, mu, 0.9459, PARAMS, 0.4, 3.5, 0.85, 50.0)
                for mu in (1.2, 0.7))
    assert np.all(wet <= dry + 1e-9) and np.any(wet < 0.8 * dry)  # sqrt(0.7 / 1.2) = 0.76


@pytest.mark.parametrize("mu", [1.2, 0.7])
def test_a_plan_before_the_hairpin_ends_under_the_envelope(hard, mu):
    """On the main straight 50 m before the 4.2 m hairpin, at the envelope's speed there (a
    viable start): the plan's last state is under the envelope of the believed eta, and the car
    brakes now."""
    mpcc = MPCC(hard, MPCCConfig(solver="fatrop"))
    eta = eta_from_mu(mu)
    envelope = mpcc.speed_envelope(eta)
    theta0 = 200.0
    xc, yc, phi = hard.pose(theta0)
    x0 = np.array([xc, yc, phi, float(hard.sample(envelope, theta0)), 0.0, 0.0, 0.0])
    for _ in range(3):  # a few periods from the same state: the warm start settles
        res = mpcc.solve(x0, theta0, eta=eta)
    assert res.success
    # The row holds at the stage's linearisation point, which the solution's theta passes by up
    # to a metre or two: 0.17 m/s per metre of the envelope's braking slope here.
    assert res.x_pred[-1, 3] <= hard.sample(envelope, res.theta_pred[-1]) + 0.5
    assert res.x_pred[-1, 3] < x0[3] - 1.0 and res.u0[1] < 0


def test_drivability_tells_a_corridor_too_narrow_for_the_hairpin(hard):
    wide = drivability(hard, PARAMS)
    assert wide["drivable"] and wide["drivable_at_edge"]
    assert wide["centre"][0] < 2.1 and wide["line"][0] > wide["turning_radius_m"]
    narrow = ReferencePath.from_export(Track.from_csv(str(HARD)).export(), half_width=2.5)
    tight = drivability(narrow, PARAMS)  # the 2 m hairpin's outside edge at 4.5 m from its centre
    assert not tight["drivable_at_edge"] and tight["edge"][0] < tight["turning_radius_m"]
    assert abs(tight["edge"][1] - wide["centre"][1]) < 10.0  # found at that hairpin


def test_a_scenarios_mu_is_the_friction_mpcc_plans_with(kart):
    from admpcc.controllers import make_controller
    from admpcc.scenarios import load_scenario

    quick = load_scenario("quick")
    assert np.array_equal(make_controller("mpcc", kart, quick).eta, eta_from_mu(1.2))
    wet = quick.with_changes({"controller.mu": 0.7})
    assert np.array_equal(make_controller("mpcc", kart, wet).eta, eta_from_mu(0.7))
