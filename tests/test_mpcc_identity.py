"""Provenance that refuses a mismatch: the MPCC's identity in states, label sets and models."""

import dataclasses
import json
import shutil
import subprocess
import sys
import warnings

import pytest

from admpcc.labels import LabelSettings, generate
from admpcc.labels.settings import LabelError
from admpcc.labels.store import LabelStore
from admpcc.model import ReferencePath
from admpcc.mpcc import MPCC, MPCCConfig
from admpcc.mpcc.identity import UNRECORDED, mpcc_identity, nlp_identity
from admpcc.paiml.model import ModelMismatchWarning, PaIMLModel
from admpcc.paiml.online import WeightPredictor
from admpcc.settings import from_dict
from admpcc.training.train import train


def test_the_identity_names_the_problem_not_the_solver():
    base = nlp_identity(MPCCConfig())
    assert nlp_identity(dataclasses.replace(MPCCConfig(), solver="ipopt", max_iter=7, tol=1e-6)) == base
    assert nlp_identity(dataclasses.replace(MPCCConfig(), T_h=10)) != base
    assert nlp_identity(dataclasses.replace(MPCCConfig(), profile_factor=0.8)) != base
    # The same in another process: a hash of the serialised graph, nothing of this process's.
    code = "from admpcc.mpcc import MPCCConfig; from admpcc.mpcc.identity import nlp_identity; print(nlp_identity(MPCCConfig()))"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == base


def test_states_labels_and_models_record_their_mpcc(small_states, small_labels, tmp_path):
    states = json.loads((small_states / "manifest.json").read_text())
    labels = LabelStore(small_labels).manifest()
    identity = nlp_identity(from_dict(MPCCConfig, labels["mpcc"]))
    assert states["mpcc_identity"] == labels["mpcc_identity"] == identity
    model = train([small_labels], tmp_path / "m", trees=2, depth=2, include_invalid=True)
    assert model.sidecar["mpcc"] == {"identity": identity, "settings": labels["mpcc"]}
    assert PaIMLModel.load(tmp_path / "m").sidecar["mpcc"]["identity"] == identity


def _relabelled(small_labels, tmp_path, identity):
    other = tmp_path / "other"
    shutil.copytree(small_labels, other)
    manifest = LabelStore(other).manifest()
    manifest["mpcc_identity"] = identity
    (other / "manifest.json").write_text(json.dumps(manifest))
    return other


@pytest.mark.parametrize("identity", ["0123456789abcdef", UNRECORDED])
def test_train_refuses_label_sets_of_different_mpccs(small_labels, tmp_path, identity):
    other = _relabelled(small_labels, tmp_path, identity)
    with pytest.raises(LabelError, match=f"different MPCCs.*{identity}.*labels generate"):
        train([small_labels, other], tmp_path / "m", trees=2, depth=2, include_invalid=True)


def test_generate_refuses_to_continue_a_set_of_another_mpcc(small_states, small_labels, tmp_path):
    other = _relabelled(small_labels, tmp_path, "0123456789abcdef")
    with pytest.raises(LabelError, match="MPCC 0123456789abcdef.*formulation changed"):
        generate(small_states, other, settings=LabelSettings(H=10, iters=2), progress=False)


def test_a_model_of_another_mpcc_warns_naming_both(small_labels, tmp_path, kart):
    model = train([small_labels], tmp_path / "m", trees=2, depth=2, include_invalid=True)
    # Not compiled (a solver option, outside the identity): no compiler run for the test.
    config = dataclasses.replace(from_dict(MPCCConfig, model.sidecar["mpcc"]["settings"]), compiled=False)
    ref = ReferencePath.from_export(kart.export())
    own = MPCC(ref, config)
    assert mpcc_identity(own) == nlp_identity(config)  # from the MPCC's own NLP, the same
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        WeightPredictor(model, mpcc=own)  # its own MPCC: silent
    other = dataclasses.replace(config, T_h=12)
    with pytest.warns(ModelMismatchWarning) as caught:
        WeightPredictor(model, mpcc=MPCC(ref, other))
    text = str(caught[0].message)
    assert model.sidecar["mpcc"]["identity"] in text and nlp_identity(other) in text
    assert "T_h: 20 -> 12" in text and "admpcc paiml train" in text
    model.sidecar["mpcc"] = None  # a model from before identities were recorded
    with pytest.warns(ModelMismatchWarning, match="records none"):
        WeightPredictor(model, mpcc=own)
