"""PaIML in the control loop: which model a track gets, and the weights ``q`` for the MPCC from
what the controller believes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .features import TRACK_BOUND, feature_function, same_track, track_identity
from .model import ANY_TRACK_MODEL, PAPER_MODEL, ModelError, PaIMLModel, read_sidecar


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
    is checked (:mod:`admpcc.paiml.features`)."""

    def __init__(self, model: PaIMLModel | str | Path | None = None, period: int = 1, params=None, ref=None):
        if period < 1:
            raise ValueError(f"the q update period must be >= 1 control step, got {period}")
        if isinstance(model, PaIMLModel):
            if ref is not None:
                check_track(model, ref)
        else:
            model = model_for_track(ref, model)
        self.model = model
        try:
            self._features = feature_function(self.model.sidecar["feature_set"], ref)
        except ValueError as e:
            raise ModelError(str(e)) from None
        self.period, self.params = period, params
        self.reset()

    @classmethod
    def from_settings(cls, settings, params=None, ref=None) -> WeightPredictor:
        """The predictor a :class:`admpcc.paiml.PaimlSettings` describes."""
        return cls(settings.model, settings.q_period, params, ref)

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
