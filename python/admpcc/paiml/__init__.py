"""PaIML (paper §III-C, SPEC §7): the MPCC's weights ``q`` predicted online from the friction
the controller believes and the car's state, learned from the Diff-MPCC's labels.

* :mod:`.features`: the feature function, the same for labels, training and online use.
* :mod:`.train`: ``admpcc paiml train``: one XGBoost regressor of ``log q`` per weight, validated.
* :mod:`.model`: a model on disk (UBJ boosters and a JSON sidecar) and its predictions.
* :mod:`.online`: :class:`WeightPredictor`, the controllers' source of ``q``.
"""

from .features import FEATURE_SETS, PAPER_FEATURES, paper_features
from .model import DEFAULT_MODEL, ModelError, PaIMLModel
from .online import WeightPredictor

__all__ = ["DEFAULT_MODEL", "FEATURE_SETS", "ModelError", "PAPER_FEATURES", "PaIMLModel", "WeightPredictor",
           "paper_features"]
