"""PaIML in the control loop: the weights ``q`` for the MPCC from what the controller believes."""

from __future__ import annotations

import numpy as np

from .features import feature_function
from .model import ModelError, PaIMLModel


class WeightPredictor:
    """Predicts ``q`` every ``period`` control steps (holding it in between) from the state,
    the progress and the controller's ``eta``; counts the steps whose features were clamped to
    the model's training ranges (``clamped``). ``ref``: the track's centre line, which a model
    of the ``preview`` feature set needs (:mod:`admpcc.paiml.features`)."""

    def __init__(self, model: PaIMLModel | None = None, period: int = 1, params=None, ref=None):
        if period < 1:
            raise ValueError(f"the q update period must be >= 1 control step, got {period}")
        self.model = model or PaIMLModel.load()
        try:
            self._features = feature_function(self.model.sidecar["feature_set"], ref)
        except ValueError as e:
            raise ModelError(str(e)) from None
        self.period, self.params = period, params
        self.reset()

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

