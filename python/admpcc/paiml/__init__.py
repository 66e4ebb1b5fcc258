"""PaIML (paper §III-C, SPEC §7): the MPCC's weights ``q`` predicted online from the friction
the controller believes and the car's state, learned from the Diff-MPCC's labels.

* :mod:`.features`: the feature function, the same for labels, training and online use.
* :mod:`.train`: ``admpcc paiml train``: one XGBoost regressor of ``log q`` per weight, validated.
* :mod:`.model`: a model on disk (UBJ boosters and a JSON sidecar) and its predictions.
* :mod:`.online`: :class:`WeightPredictor`, the controllers' source of ``q``, and which model a
  track gets (:func:`model_for_track`).
"""

from .features import FEATURE_SETS, PAPER_FEATURES, paper_features
from .model import ANY_TRACK_MODEL, PAPER_MODEL, ModelError, PaIMLModel
from .online import WeightPredictor, model_for_track

__all__ = ["ANY_TRACK_MODEL", "FEATURE_SETS", "ModelError", "PAPER_FEATURES", "PAPER_MODEL", "PaIMLModel",
           "WeightPredictor", "model_for_track", "paper_features"]
