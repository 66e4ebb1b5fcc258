"""PaIML (paper §III-C, SPEC §7): the MPCC's weights ``q`` predicted online from the friction
the controller believes and the car's state, learned from the Diff-MPCC's labels (training is
:mod:`admpcc.training`'s, above the labels; this package is what the controllers use online).

* :mod:`.features`: the feature function, the same for labels, training and online use.
* :mod:`.model`: a model on disk (UBJ boosters and a JSON sidecar) and its predictions.
* :mod:`.online`: :class:`WeightPredictor`, the controllers' source of ``q``, and which model a
  track gets (:func:`model_for_track`).
"""

from .._lazy import lazy

_EXPORTS = {"FEATURE_SETS": "features", "PAPER_FEATURES": "features", "paper_features": "features",
            "ANY_TRACK_MODEL": "model", "PAPER_MODEL": "model", "ModelError": "model", "PaIMLModel": "model",
            "WeightPredictor": "online", "model_for_track": "online", "PaimlSettings": "settings"}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy(globals(), _EXPORTS)
