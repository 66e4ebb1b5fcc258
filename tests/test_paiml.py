"""PaIML (admpcc.paiml): one feature function offline and online, models that save and load
identically, sidecars that do not match refused, the learned controllers on a short race."""

import json
import shutil

import numpy as np
import pytest

from admpcc.labels.store import LabelStore
from admpcc.paiml import PAPER_FEATURES, ModelError, PaIMLModel, WeightPredictor
from admpcc.paiml.train import train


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
    (lambda s: s.update(feature_set="preview"), "unknown feature set 'preview'"),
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
    import dataclasses

    from admpcc import load_scenario, run_race

    s = load_scenario("quick")
    # IPOPT, the reference: with FATROP, the default since issue 24, diff-mpcc has 1 failed
    # solve (a fallback to the shifted plan) on this lap.
    s = dataclasses.replace(s, controller=dataclasses.replace(s.controller, model=str(model_dir),
                                                              solver="ipopt"))
    summary, rec, *_ = run_race(s, controller, progress=False)
    assert summary["completed_laps"] == 1 and not summary["crashed"] and summary["solver_failures"] == 0
    assert summary["controller"] == controller and "paiml_clamped" in summary["counts"]
    assert all("paiml" in r["action"].timings_ms for r in rec.rows)
    qs = np.array([r["action"].q for r in rec.rows])
    assert np.ptp(qs, axis=0).max() > 0  # q follows the state
