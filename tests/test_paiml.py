"""PaIML (admpcc.paiml): one feature function offline and online, models that save and load
identically, sidecars that do not match refused, the learned controllers on a short race."""

import json
import shutil

import numpy as np
import pytest

from admpcc.labels.store import LabelStore
from admpcc.paiml import PAPER_FEATURES, ModelError, PaIMLModel, WeightPredictor
from admpcc.training.train import train


@pytest.fixture(scope="module")
def model_dir(small_labels, tmp_path_factory):
    out = tmp_path_factory.mktemp("model")
    train([small_labels], out, trees=20, depth=3, include_invalid=True)
    return out


def test_features_are_the_same_offline_and_online(small_labels, model_dir):
    online = WeightPredictor(PaIMLModel.load(model_dir))
    for r in LabelStore(small_labels).table().to_pylist():
        x = np.array([r[n] for n in ("X", "Y", "phi", "vx", "vy", "r", "delta")])
        eta = np.array([r[f"eta_{n}"] for n in ("Dr", "Cr", "Br", "Df", "Cf", "Bf", "Ca")])
        assert online.features(x, r["theta"], eta).tolist() == [r[f"f_{n}"] for n in PAPER_FEATURES]


def test_model_saves_loads_and_predicts_identically(small_labels, model_dir, tmp_path):
    model = PaIMLModel.load(model_dir)
    sidecar = model.sidecar
    assert sidecar["features"] == list(PAPER_FEATURES) and sidecar["target_transform"] == "log"
    assert sidecar["labels"][0]["rows_used"] == sidecar["training"]["rows"] >= 10
    assert {"leave_one_friction_out", "kfold_5"} <= set(sidecar["metrics"])
    assert set(sidecar["metrics"]["leave_one_friction_out"]) == {"0.8", "1.2"}
    copy = model.save(tmp_path / "copy")
    again = PaIMLModel.load(copy)
    rng = np.random.default_rng(0)
    for f in rng.uniform(model.lo - 1, model.hi + 1, size=(40, len(PAPER_FEATURES))):
        q1, c1 = model.predict(f)
        q2, c2 = again.predict(f)
        assert np.array_equal(q1, q2) and c1 == c2
        assert np.all(q1 >= model.q_low) and np.all(q1 <= model.q_high)
    # online (trees as arrays) against XGBoost's own batch prediction
    f = rng.uniform(model.lo, model.hi, size=(40, len(PAPER_FEATURES)))
    np.testing.assert_allclose([np.log(model.predict(v)[0]) for v in f],
                               np.clip(model.predict_log(f), np.log(model.q_low), np.log(model.q_high)), atol=1e-5)
    inside, clamped = model.predict((model.lo + model.hi) / 2)
    assert not clamped and model.predict(model.hi + 1)[1]


@pytest.mark.parametrize("change, message", [
    (lambda s: s.update(features=list(reversed(s["features"]))), "do not match feature set 'paper'"),
    (lambda s: s.update(target_transform="identity"), "transform 'identity'"),
    (lambda s: s.update(xgboost_version="1.7.6"), "trained with xgboost 1.7.6"),
    (lambda s: s.update(feature_set="road"), "unknown feature set 'road'"),
    (lambda s: s.update(feature_set="preview"), "do not match feature set 'preview'"),
    (lambda s: s.update(format="admpcc paiml 0"), "format 'admpcc paiml 0'"),
])
def test_mismatched_sidecar_is_refused(model_dir, tmp_path, change, message):
    bad = tmp_path / "bad"
    shutil.copytree(model_dir, bad)
    sidecar = json.loads((bad / "paiml.json").read_text())
    change(sidecar)
    (bad / "paiml.json").write_text(json.dumps(sidecar))
    with pytest.raises(ModelError, match=message):
        PaIMLModel.load(bad)


def test_missing_model_is_a_clear_error(tmp_path):
    with pytest.raises(ModelError, match="not a PaIML model"):
        PaIMLModel.load(tmp_path)


@pytest.mark.parametrize("controller", ["diff-mpcc", "ad-mpcc"])
def test_learned_controllers_drive_a_short_race(model_dir, controller):
    from admpcc import load_scenario, run_race

    s = load_scenario("quick").with_changes({"controller.paiml.model": str(model_dir)})
    summary, rec, *_ = run_race(s, controller, progress=False)
    assert summary["completed_laps"] == 1 and summary["outcome"] == "completed"
    assert summary["solver_failures"] <= 2  # the default solver, FATROP, falls back now and then
    assert summary["controller"] == controller and "paiml_clamped" in summary["counts"]
    assert all("paiml" in r["action"].timings_ms for r in rec.rows)
    qs = np.array([r["action"].q for r in rec.rows])
    assert np.ptp(qs, axis=0).max() > 0  # q follows the state


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["diff-mpcc", "ad-mpcc"])
def test_the_shipped_model_steers_the_default_mpcc(controller):
    """With the defaults (FATROP, the model the track gets): the lap is driven, and every step's
    q is the shipped model's prediction at the state and eta the controller saw then."""
    from admpcc import load_scenario, run_race
    from admpcc.paiml import ANY_TRACK_MODEL, model_for_track

    summary, rec, *_ = run_race(load_scenario("quick"), controller, progress=False)
    assert summary["outcome"] == "completed" and summary["solver_failures"] <= 5
    assert summary["paiml_model"] == PaIMLModel.load(ANY_TRACK_MODEL).label  # kart is not the paper's track
    model = model_for_track(None, ANY_TRACK_MODEL)
    online = WeightPredictor(model, ref=_kart_ref())
    for r in rec.rows[::25]:
        obs, action = r["obs"], r["action"]
        q, _ = model.predict(online.features(obs.state, obs.theta, action.eta))
        np.testing.assert_allclose(action.q, q, rtol=1e-12)
    assert summary["counts"]["paiml_clamped"] < summary["steps"]


def _kart_ref():
    from admpcc import Track
    from admpcc.model import ReferencePath
    from admpcc.tracks import resolve_track

    return ReferencePath.from_export(Track.from_csv(resolve_track("kart")).export())


def _ref(export):
    from admpcc.model import ReferencePath

    return ReferencePath.from_export(export)


def test_preview_features_on_a_circle_and_on_a_straight():
    from admpcc.model import eta_from_mu
    from admpcc.paiml.features import CORNER_CAP_M, PREVIEW_FEATURES, RoadPreview

    eta = eta_from_mu(1.2)
    s = np.linspace(0.0, 2 * np.pi, 2000, endpoint=False)
    for radius, sign in ((20.0, 1.0), (60.0, -1.0)):  # anticlockwise (left), clockwise (right)
        ring = _sim_track(radius * np.cos(s), sign * radius * np.sin(s))
        preview = RoadPreview(_ref(ring.export()))
        x0, y0, phi0 = preview.ref.pose(10.0)
        f = dict(zip(PREVIEW_FEATURES, preview.features([x0, y0, phi0, 12.0, 0.0, 0.0, 0.0], 10.0, eta)))
        for t in ("ay_0.5s", "ay_1s", "ay_2s"):  # v^2 / R everywhere ahead, left positive
            assert np.isclose(f[t], sign * 144.0 / radius, rtol=2e-3)
        assert abs(f["e_c"]) < 1e-6 and abs(f["dpsi"]) < 1e-6
        assert f["corner_m"] == (0.0 if radius < 30.0 else CORNER_CAP_M)
    # A stadium: on its straight nothing bends, and the next corner is where the half circle starts.
    from test_mpcc import stadium_export

    preview = RoadPreview(_ref(stadium_export(radius=20.0)))
    x0, y0, phi0 = preview.ref.pose(50.0)
    f = dict(zip(PREVIEW_FEATURES, preview.features([x0, y0 + 1.0, phi0 + 0.1, 10.0, 0.5, 0.0, 0.0], 50.0, eta)))
    assert abs(f["ay_0.5s"]) < 1e-3 and abs(f["ay_1s"]) < 1e-3
    assert np.isclose(f["e_c"], -1.0, atol=1e-6) and np.isclose(f["dpsi"], 0.1) and f["vy"] == 0.5
    assert np.isclose(f["corner_m"], 100.0, atol=0.5)  # the straight ends at 150 m


def _sim_track(x, y):
    from admpcc import _sim

    return _sim.Track.from_arrays(x, y, np.full(x.size, 4.0), np.full(x.size, 4.0))


def test_a_preview_model_round_trips_and_its_online_features_are_the_training_ones(small_labels, tmp_path):
    from admpcc.labels.store import LabelStore
    from admpcc.paiml.features import PREVIEW_FEATURES
    from admpcc.training.train import _track_ref, load_rows

    out = tmp_path / "preview"
    train([small_labels], out, trees=10, depth=3, include_invalid=True, feature_set="preview")
    model = PaIMLModel.load(out)
    assert model.sidecar["feature_set"] == "preview" and model.sidecar["features"] == list(PREVIEW_FEATURES)
    with pytest.raises(ModelError, match="centre line"):
        WeightPredictor(model)
    scenario = LabelStore(small_labels).manifest()["states"]["scenario"]
    online = WeightPredictor(model, ref=_track_ref(scenario))
    X, *_ = load_rows([small_labels], "preview", include_invalid=True)
    rows = [r for r in LabelStore(small_labels).table().to_pylist() if r["status"] == "ok"]
    for r, trained in zip(rows, X):
        x = np.array([r[n] for n in ("X", "Y", "phi", "vx", "vy", "r", "delta")])
        eta = np.array([r[f"eta_{n}"] for n in ("Dr", "Cr", "Br", "Df", "Cf", "Bf", "Ca")])
        assert np.array_equal(online.features(x, r["theta"], eta), trained)
    assert np.all(np.isfinite(online(x, r["theta"], eta)))


def test_a_theta_model_is_refused_on_another_track_and_the_default_follows_the_track(
        small_labels, model_dir, kart, oschersleben):
    from admpcc.paiml import ANY_TRACK_MODEL, PAPER_MODEL, model_for_track

    kart_ref, osch_ref = _ref(kart.export()), _ref(oschersleben.export())
    own = PaIMLModel.load(model_dir)  # the paper's features, trained on the kart's labels
    assert own.sidecar["track"]["name"] == "kart"
    assert WeightPredictor(own, ref=kart_ref).model is own
    for model in (own, str(model_dir)):
        with pytest.raises(ModelError, match=r"theta means nothing here.*any-track model.*admpcc paiml train"):
            WeightPredictor(model, ref=osch_ref)
    # The same centre line at another scale is another track.
    from admpcc import Track
    from conftest import REPO

    big = Track.from_csv(REPO / "tracks" / "kart.csv", scale=1.1)
    with pytest.raises(ModelError, match="theta means nothing here"):
        WeightPredictor(own, ref=_ref(big.export()))
    assert model_for_track(osch_ref).folder == PAPER_MODEL
    assert model_for_track(kart_ref).folder == ANY_TRACK_MODEL
    assert model_for_track(kart_ref).sidecar["feature_set"] == "preview"


def test_paper_features_train_on_one_track_only(small_labels, tmp_path):
    from pathlib import Path

    paper = Path(__file__).resolve().parents[1] / "data" / "labels" / "paper"
    with pytest.raises(ValueError, match="another place on each track.*--features preview"):
        train([small_labels, paper], tmp_path / "m", trees=2, depth=2, include_invalid=True)


def test_a_theta_model_without_its_track_is_refused(model_dir, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(model_dir, bad)
    sidecar = json.loads((bad / "paiml.json").read_text())
    del sidecar["track"]
    (bad / "paiml.json").write_text(json.dumps(sidecar))
    with pytest.raises(ModelError, match="names no track"):
        PaIMLModel.load(bad)
