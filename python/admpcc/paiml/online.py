"""PaIML in the control loop: which model a track gets, and the weights ``q`` for the MPCC from
what the controller believes."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..mpcc.identity import UNRECORDED, differences, mpcc_identity
from .features import TRACK_BOUND, feature_function, same_track, track_identity
from .model import ANY_TRACK_MODEL, PAPER_MODEL, ModelError, ModelMismatchWarning, PaIMLModel, read_sidecar


def fits_track(sidecar: dict, ref) -> bool:
    """Whether the features of the model with ``sidecar`` mean on the centre line ``ref`` what
    they meant in training: always for road-ahead features, on the training track only for
    features with ``theta``."""
    if sidecar["feature_set"] not in TRACK_BOUND:
        return True
    return same_track(sidecar["track"], track_identity(ref))


def check_track(model: PaIMLModel, ref) -> None:
    """:class:`ModelError`, saying what to use instead, unless ``model`` :func:`fits_track` ``ref``."""
    if fits_track(model.sidecar, ref):
        return
    t = model.sidecar["track"]
    raise ModelError(
        f"PaIML model {model.label} has the {model.sidecar['feature_set']!r} features, with theta, the "
        f"progress along its training track {t['name']} x {t['scale']:g} ({t['length_m']:.1f} m), and this "
        f"track is another ({ref.length:.1f} m): theta means nothing here. Use the any-track model (leave "
        f"--model out, or --model {ANY_TRACK_MODEL}), or train one for this track: `admpcc labels collect "
        f"--track NAME --scale S`, `admpcc labels generate`, `admpcc paiml train`")


def check_mpcc(model: PaIMLModel, mpcc) -> bool:
    """Whether ``model`` was trained on labels of the :class:`admpcc.mpcc.MPCC` ``mpcc``
    (:mod:`admpcc.mpcc.identity`); where not, a :class:`ModelMismatchWarning` names both and says
    how to train one for this MPCC."""
    trained = model.sidecar.get("mpcc") or {}
    recorded = trained.get("identity", UNRECORDED)
    identity = mpcc_identity(mpcc)
    if recorded == identity:
        return True
    changed = differences(trained.get("settings"), mpcc.config)
    why = ("it records none: it was trained before models recorded their MPCC" if recorded == UNRECORDED
           else "; ".join(changed) or "the same settings, but the formulation or the vehicle changed since")
    warnings.warn(f"PaIML model {model.label} was trained on labels of MPCC {recorded}, and steers MPCC {identity} "
                  f"here ({why}): its weights answer another problem. Train one for this MPCC: `admpcc labels "
                  f"collect --out STATES`, `admpcc labels generate STATES --out LABELS`, `admpcc paiml train "
                  f"LABELS --out MODEL`", ModelMismatchWarning, stacklevel=3)
    return False


def model_for_track(ref=None, folder=None) -> PaIMLModel:
    """The model in ``folder``, checked against the centre line ``ref`` (:func:`check_track`);
    without ``folder``, the paper's model (:data:`PAPER_MODEL`) on its own track (or without
    ``ref``) and the any-track model (:data:`ANY_TRACK_MODEL`) on any other."""
    if folder is not None:
        model = PaIMLModel.load(Path(folder))
        if ref is not None:
            check_track(model, ref)
        return model
    paper = ref is None or fits_track(read_sidecar(PAPER_MODEL), ref)
    return PaIMLModel.load(PAPER_MODEL if paper else ANY_TRACK_MODEL)


class WeightPredictor:
    """Predicts ``q`` every ``period`` control steps (holding it in between) from the state,
    the progress and the controller's ``eta``; counts the steps whose features were clamped to
    the model's training ranges (``clamped``). ``model``: a :class:`PaIMLModel`, a model folder,
    or None for the track's default (:func:`model_for_track`); ``ref``: the track's centre line,
    which a model of the ``preview`` feature set needs and against which a model with ``theta``
    is checked (:mod:`admpcc.paiml.features`); ``mpcc``: the :class:`admpcc.mpcc.MPCC` the weights
    steer, against which the model's is checked (:func:`check_mpcc`, a warning where they differ)."""

    def __init__(self, model: PaIMLModel | str | Path | None = None, period: int = 1, params=None, ref=None,
                 mpcc=None):
        if period < 1:
            raise ValueError(f"the q update period must be >= 1 control step, got {period}")
        if isinstance(model, PaIMLModel):
            if ref is not None:
                check_track(model, ref)
        else:
            model = model_for_track(ref, model)
        self.model = model
        if mpcc is not None:
            check_mpcc(model, mpcc)
        try:
            self._features = feature_function(self.model.sidecar["feature_set"], ref)
        except ValueError as e:
            raise ModelError(str(e)) from None
        self.period, self.params = period, params
        self.reset()

    @classmethod
    def from_settings(cls, settings, params=None, ref=None, mpcc=None) -> WeightPredictor:
        """The predictor a :class:`admpcc.paiml.PaimlSettings` describes."""
        return cls(settings.model, settings.q_period, params, ref, mpcc)

    def reset(self) -> None:
        self.clamped, self._k, self.q = 0, 0, None

    def features(self, x, theta: float, eta) -> np.ndarray:
        """The model's features (its feature set's function of :mod:`admpcc.paiml.features`)."""
        return self._features(x, theta, eta, self.params)

    def __call__(self, x, theta: float, eta) -> np.ndarray:
        if self.q is None or self._k % self.period == 0:
            self.q, clamped = self.model.predict(self.features(x, theta, eta))
            self.clamped += clamped
        self._k += 1
        return self.q
