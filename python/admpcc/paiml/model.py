"""A PaIML model on disk and online: one XGBoost regressor per weight, and a JSON sidecar.

``MODEL_DIR/q_c.ubj``, ``q_l.ubj``, ``q_v.ubj`` are the boosters (XGBoost's UBJSON format, no
pickle); ``MODEL_DIR/paiml.json`` names the feature set and its order, the target transform
(``log``: each booster predicts ``log q``), the box ``Q`` the predictions are clipped to, the
training ranges of the features (online features outside them are clamped to them and counted),
the xgboost version, the label sets it was trained on, for a feature set with ``theta`` the track
(:func:`admpcc.paiml.features.track_identity`), and its validation metrics. Loading checks
the sidecar and refuses a model whose feature order, transform or xgboost major version differ
from what this code computes.

Online, the boosters' trees are evaluated as numpy arrays (:mod:`admpcc.paiml.trees`), checked
against XGBoost's own predictions when the model is loaded; batch predictions use XGBoost.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..defaults import Q_HIGH, Q_LOW
from .features import FEATURE_SETS, TRACK_BOUND
from .trees import TreeEnsemble

FORMAT = "admpcc paiml 1"
SIDECAR = "paiml.json"
WEIGHTS = ("q_c", "q_l", "q_v")
TRANSFORM = "log"
MODELS = Path(__file__).resolve().parents[1] / "data" / "models"
PAPER_MODEL = MODELS / "paper"
"""The paper's model, shipped with the package: its features, trained by ``admpcc paiml train`` on
``data/labels/paper`` (the paper's track only)."""
ANY_TRACK_MODEL = MODELS / "any-track"
"""The any-track model, shipped with the package: the road-ahead features (``preview``), trained on
the label sets of several circuits (its sidecar lists them)."""

# OpenMP's threads spin while waiting: training and batch predictions on one passive thread.
os.environ.setdefault("OMP_WAIT_POLICY", "passive")


class ModelError(ValueError):
    """A model folder that this code cannot use; the message says why."""


class ModelMismatchWarning(UserWarning):
    """A model steers an MPCC other than the one whose labels it was trained on."""


def xgboost_version() -> str:
    # XGBoost only where boosters are read or checked: every controller imports this module, and
    # the online prediction walks the trees as numpy arrays (admpcc.paiml.trees).
    import xgboost

    return xgboost.__version__


class PaIMLModel:
    """The three boosters and the sidecar of a model (module docstring)."""

    def __init__(self, boosters: list, sidecar: dict, folder=None):
        self.boosters, self.sidecar = boosters, sidecar
        self.folder = None if folder is None else Path(folder)
        self.features = tuple(sidecar["features"])
        ranges = np.asarray(sidecar["feature_ranges"], dtype=float)
        self.lo, self.hi = ranges[:, 0], ranges[:, 1]
        self.q_low, self.q_high = (np.asarray(b, dtype=float) for b in sidecar["box"])
        for b in boosters:
            b.set_param({"nthread": 1})
        self.trees = TreeEnsemble(boosters)
        rng = np.random.default_rng(0)
        self.trees.check(boosters, rng.uniform(self.lo, self.hi, size=(64, self.lo.size)))

    @classmethod
    def load(cls, folder=None) -> "PaIMLModel":
        """The model in ``folder`` (default: the paper's, :data:`PAPER_MODEL`), its sidecar checked."""
        import xgboost

        folder = Path(folder) if folder is not None else PAPER_MODEL
        sidecar = read_sidecar(folder)
        boosters = []
        for name in WEIGHTS:
            booster = xgboost.Booster()
            try:
                booster.load_model(str(folder / f"{name}.ubj"))
            except xgboost.core.XGBoostError as e:
                raise ModelError(f"{folder / f'{name}.ubj'}: cannot load ({str(e).splitlines()[0]})") from None
            boosters.append(booster)
        return cls(boosters, sidecar, folder)

    @property
    def label(self) -> str:
        """The model's folder, as messages and summaries name it (a shipped one by its name)."""
        if self.folder is None:
            return "(a model in memory)"
        return f"{self.folder.name} (shipped)" if self.folder.parent == MODELS else str(self.folder)

    def save(self, folder) -> Path:
        folder = self.folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        for name, booster in zip(WEIGHTS, self.boosters):
            booster.save_model(str(folder / f"{name}.ubj"))
        (folder / SIDECAR).write_text(json.dumps(self.sidecar, indent=2) + "\n")
        return folder

    def clamp(self, features) -> tuple[np.ndarray, bool]:
        """``features`` clamped to the training ranges, and whether any was outside them."""
        f = np.asarray(features, dtype=float)
        clamped = np.clip(f, self.lo, self.hi)
        return clamped, bool(np.any(clamped != f))

    def predict_log(self, features: np.ndarray) -> np.ndarray:
        """``log q`` for rows of (already clamped) features, shape ``(n, 3)``, by XGBoost."""
        import xgboost

        d = xgboost.DMatrix(np.atleast_2d(np.asarray(features, dtype=np.float32)))
        return np.column_stack([b.predict(d) for b in self.boosters])

    def predict(self, features) -> tuple[np.ndarray, bool]:
        """``q`` for one feature vector, clipped to the box ``Q``; and whether a feature was
        clamped to its training range."""
        f, clamped = self.clamp(features)
        return np.clip(np.exp(self.trees.predict(f)), self.q_low, self.q_high), clamped


def read_sidecar(folder) -> dict:
    """The checked sidecar of the model in ``folder`` (:func:`check_sidecar`), without its boosters."""
    path = Path(folder) / SIDECAR
    if not path.is_file():
        raise ModelError(f"{folder}: not a PaIML model (no {SIDECAR}; train one with `admpcc paiml train`)")
    try:
        sidecar = json.loads(path.read_text())
    except ValueError as e:
        raise ModelError(f"{path}: not valid JSON ({e})") from None
    check_sidecar(sidecar, str(path))
    return sidecar


def check_sidecar(sidecar: dict, where: str) -> None:
    """:class:`ModelError` unless this code computes the sidecar's features and transform with
    the same xgboost major version."""
    if sidecar.get("format") != FORMAT:
        raise ModelError(f"{where}: format {sidecar.get('format')!r}, this code reads {FORMAT!r}")
    fs = sidecar.get("feature_set")
    if fs not in FEATURE_SETS:
        raise ModelError(f"{where}: unknown feature set {fs!r} (known: {', '.join(FEATURE_SETS)})")
    if list(sidecar.get("features", [])) != list(FEATURE_SETS[fs]):
        raise ModelError(f"{where}: features {sidecar.get('features')} do not match feature set {fs!r}, "
                         f"which is {list(FEATURE_SETS[fs])} in this order")
    if sidecar.get("target_transform") != TRANSFORM or list(sidecar.get("weights", [])) != list(WEIGHTS):
        raise ModelError(f"{where}: targets {sidecar.get('weights')} with transform "
                         f"{sidecar.get('target_transform')!r}; this code expects {list(WEIGHTS)} with {TRANSFORM!r}")
    major, ours = str(sidecar.get("xgboost_version", "?")).split(".")[0], xgboost_version().split(".")[0]
    if major != ours:
        raise ModelError(f"{where}: trained with xgboost {sidecar.get('xgboost_version')}, this is "
                         f"{xgboost_version()}: retrain it with `admpcc paiml train`")
    if len(sidecar.get("feature_ranges", [])) != len(sidecar["features"]) or len(sidecar.get("box", [])) != 2:
        raise ModelError(f"{where}: feature_ranges or box missing")
    track = sidecar.get("track")
    if fs in TRACK_BOUND and not (isinstance(track, dict) and {"name", "length_m", "points"} <= set(track)):
        raise ModelError(f"{where}: the {fs!r} features include theta but the sidecar names no track "
                         f"(retrain it with `admpcc paiml train`)")


def default_box() -> list:
    return [list(Q_LOW), list(Q_HIGH)]
