"""Training PaIML from Diff-MPCC labels (``admpcc paiml train``): above :mod:`admpcc.labels`,
whose sets it reads, and below nothing but the command line; the model it writes is
:mod:`admpcc.paiml`'s, which the controllers use online.

* :mod:`.train`: one XGBoost regressor of ``log q`` per weight, validated.
* :mod:`.cli`: the ``admpcc paiml train`` command.
"""

from .._lazy import lazy

_EXPORTS = {"train": "train", "load_rows": "train", "format_metrics": "train"}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy(globals(), _EXPORTS)
