"""The friction map (admpcc.grip), the MHE's prior centres, and the controllers' grip setting."""


import numpy as np
import pytest

from admpcc.defaults import MHE_MULTI
from admpcc.estimation import MHE, MHEConfig
from admpcc.estimation.identification import drive, ramp_ay
from admpcc.grip import GripBelief, GripMap, GripSettings
from admpcc.model import VehicleParams, effective_peak_friction, eta_from_mu
from admpcc.scenarios import ScenarioError, load_scenario, parse_scenario


class Feed:
    """An MHE whose every update is offered to a belief, at the distance the car has driven."""

    def __init__(self, mhe, belief):
        self.mhe, self.belief, self.s, self.k = mhe, belief, 0.0, 0
        self.params, self.reset = mhe.params, mhe.reset

    def update(self, x, u):
        eta = self.mhe.update(x, u)
        self.s, self.k = self.s + 0.05 * x[3], self.k + 1
        self.belief.observe(0.05 * self.k, x, self.s, eta)
        return eta

    @property
    def effective_mu(self):
        return self.mhe.effective_mu


# The map's cautious value alone, without the build-up (test_verified has its tests).
_NO_CAUTION = GripSettings(caution="none")


def test_a_straight_at_constant_speed_leaves_the_map_unchanged():
    belief = GripBelief(1000.0, VehicleParams(), _NO_CAUTION)
    straight = lambda t: 0.0  # noqa: E731
    drive(lambda t: 0.7, straight, Feed(MHE(MHEConfig(**MHE_MULTI)), belief), t_end=4.0, accel_of_t=straight)
    assert belief.map.samples == 0 and belief.map.lowest() == np.inf
    assert np.all(belief.map.weight == 0)
    eta = eta_from_mu(1.2)
    assert belief.stages(eta) is eta  # nothing known: the MHE's estimate as it is


def test_a_limit_corner_teaches_the_map_the_road_and_the_plan_is_lowered_there():
    belief = GripBelief(1000.0, VehicleParams(), _NO_CAUTION)
    drive(lambda t: 0.6, ramp_ay(0.9 * 0.6), Feed(MHE(MHEConfig(**MHE_MULTI)), belief), t_end=4.0)
    m = belief.map
    assert m.samples > 20
    known = np.isfinite(m.mean) & (m.weight >= m.settings.min_weight)
    assert abs(np.median(m.mean[known]) - 0.6) < 0.06
    stages = belief.stages(eta_from_mu(1.2))
    theta = (np.flatnonzero(known)[:3] + 0.5) * m.settings.cell_m
    lowered = stages(theta)
    mu = [effective_peak_friction(e)[2] for e in lowered]
    assert np.all(np.array(mu) < 0.65)
    # B C D, the cornering stiffness the MHE ties, is kept
    bcd = lowered[:, 2] * lowered[:, 1] * lowered[:, 0]
    assert np.allclose(bcd, eta_from_mu(1.2)[2] * eta_from_mu(1.2)[1] * 1.2)
    far = stages(np.array([m.length - 1.0]))  # unvisited: the MHE's estimate
    assert np.allclose(far[0], eta_from_mu(1.2))


def test_cautious_value_margin_spread_and_forgetting():
    s = GripSettings(cell_m=5.0, spread_m=10.0, half_life_s=10.0, min_weight=2.5)
    m = GripMap(100.0, s)
    assert not m.update(0.0, 52.0, 0.7, 0.5)  # tyres far from their peak: not a sample
    for k in range(2):
        assert m.update(0.1 * k, 52.0, 0.7, 0.9)
    assert m.cautious([52.0])[0] == np.inf  # two samples: not yet known
    m.update(0.2, 52.0, 0.8, 0.9)
    c = m.cautious([52.0, 42.0, 62.0, 37.0, 68.0])
    assert c[0] < np.mean([0.7, 0.7, 0.8]) and c[0] == c[1] == c[2]  # 10 m either side
    assert np.isinf(c[3]) and np.isinf(c[4])
    m.update(10.2, 0.0, 1.2, 0.0)  # one half life later, without a sample there
    assert np.isclose(m.weight[10], 1.5, rtol=0.02)
    assert np.isinf(m.cautious([0.0])[0]) and np.isinf(m.cautious([52.0])[0])  # forgotten


def test_the_map_saves_and_loads(tmp_path):
    m = GripMap(200.0)
    rng = np.random.default_rng(0)
    for k in range(100):
        m.update(0.05 * k, rng.uniform(0, 200), rng.uniform(0.6, 1.2), 0.95)
    back = GripMap.load(m.save(tmp_path / "grip.json"))
    theta = np.linspace(0, 199, 50)
    assert np.array_equal(back.cautious(theta), m.cautious(theta))
    assert np.array_equal(back.weight, m.weight) and back.samples == m.samples
    assert back.settings == m.settings and back.time == m.time
    with pytest.raises(ValueError, match="cells"):
        GripMap.from_dict({**m.to_dict(), "weight": [1.0]})


def test_settings_are_checked():
    with pytest.raises(ValueError, match="cell_m"):
        GripSettings(cell_m=0.0)
    with pytest.raises(ValueError, match="lap length"):
        GripMap(0.0)


@pytest.mark.parametrize("prior", ["paper", "identified"])
def test_mhe_prior_centre_after_the_tyres_leave_their_peak(prior):
    """A limit corner on mu 0.6, then a straight: the paper's prior drags the estimate back to
    eta_gt; the identified one keeps what the corner showed."""
    ay = lambda t: 0.9 * 0.6 * 9.81 * min(t / 0.5, 1.0) if t < 3.0 else 0.0  # noqa: E731
    rows = drive(lambda t: 0.6, ay, MHE(MHEConfig(**MHE_MULTI, prior=prior)), t_end=8.0)
    end = rows[-1, 1]
    if prior == "paper":
        assert end > 1.0
    else:
        assert abs(end - 0.6) < 0.06


def test_mhe_prior_is_checked_and_paper_ignores_recentre():
    with pytest.raises(ValueError, match="prior"):
        MHE(MHEConfig(prior="sometimes"))
    mhe = MHE()
    mhe.recentre(eta_from_mu(0.7))
    assert np.allclose(mhe.prior_centre, mhe.eta_gt)
    mhe = MHE(MHEConfig(prior="map"))
    mhe.recentre(eta_from_mu(0.7))
    assert np.isclose(mhe.prior_centre[3], 0.7)
    mhe.reset()
    assert np.allclose(mhe.prior_centre, mhe.eta_gt)


def test_scenario_grip_keys():
    base = {"track": "kart", "controller": {"grip": {"mode": "map", "margin": 2.0}, "mhe": {"prior": "identified"}}}
    s = parse_scenario(base, "t", "test")
    assert s.controller.grip.mode == "map" and s.controller.grip.margin == 2.0
    assert s.controller.mhe.prior == "identified"
    with pytest.raises(ScenarioError, match="controller.grip.mode"):
        parse_scenario({"track": "kart", "controller": {"grip": {"mode": "maybe"}}}, "t", "test")
    # The default grip is the map, so its prior needs no grip key; without the map it is refused.
    assert parse_scenario({"track": "kart", "controller": {"mhe": {"prior": "map"}}}, "t", "test").controller.mhe.prior == "map"
    with pytest.raises(ScenarioError, match="controller.mhe.prior"):
        parse_scenario({"track": "kart", "controller": {"mhe": {"prior": "map"}, "grip": {"mode": "none"}}}, "t", "test")
    ten = load_scenario("multi-surface-10")
    assert ten.laps == 10 and ten.zones == load_scenario("multi-surface").zones


@pytest.mark.slow
def test_a_race_with_the_map_logs_it_and_plots_it(tmp_path):
    from admpcc.plots import race_plots
    from admpcc.race import run_race
    from admpcc.runlog import read_log

    s = load_scenario("kart-multi")
    s = s.with_changes({"controller.grip.mode": "map"})
    summary, *_ = run_race(s, "a-mpcc", progress=False, log_path=tmp_path / "run.mcap")
    assert summary["completed_laps"] == 1
    log = read_log(tmp_path / "run.mcap")
    assert len(log.grip) == 1
    m = GripMap.from_dict(log.grip[-1][1])
    assert m.samples > 50
    for start, end, mu in log.track.zones:  # what the map learned in each slippery zone
        cells = m.cell(np.arange(start + 10.0, end - 5.0, 1.0))
        assert abs(np.nanmedian(m.mean[cells]) - mu) < 0.1
    figures = race_plots(log, tmp_path)
    assert (tmp_path / "grip.png") in figures and (tmp_path / "grip.png").stat().st_size > 10_000


def test_the_mpcc_keeps_the_lap_envelope_while_the_map_stays():
    from test_mpcc import stadium_export

    from admpcc.model import ReferencePath
    from admpcc.mpcc import MPCC

    ref = ReferencePath.from_export(stadium_export())
    mpcc, belief = MPCC(ref), GripBelief(ref.length, VehicleParams())
    for k in range(5):
        belief.map.update(0.05 * k, 200.0, 0.6, 0.95)
    eta = eta_from_mu(1.2)
    x0, y0, phi0 = ref.pose(150.0)
    x = [x0, y0, phi0, 15.0, 0, 0, 0]
    mpcc.reset(x, 150.0)
    guess = mpcc.plan_vector()
    first = belief.stages(eta)
    cached = mpcc.parameters(x, 150.0, (2, 800, 300), first, guess)
    again = mpcc.parameters(x, 150.0, (2, 800, 300), belief.stages(eta), guess)
    fresh = mpcc.parameters(x, 150.0, (2, 800, 300), lambda theta: first(theta), guess)  # no key
    assert np.array_equal(cached, fresh) and np.array_equal(again, fresh)
    version = belief.map.version
    belief.map.update(0.3, 10.0, 1.2, 0.0)  # ageing alone: the values stay to 1e-3
    assert belief.map.version == version
    belief.map.update(0.35, 300.0, 0.7, 0.95)  # a sample elsewhere: not yet known, values stay
    belief.map.update(0.4, 200.0, 0.9, 0.95)  # the known cell moves
    assert belief.map.version > version
    assert belief.stages(eta).envelope_key != first.envelope_key
