"""Reproducing the paper (``admpcc reproduce``): Tables I and II, the figures, and how robust each
controller is to other surface layouts.

* :mod:`.paper`: the paper's numbers and ratios.
* :mod:`.plan`: the races (and the seeded layouts of the robustness table).
* the races run on an executor, resumably, through :mod:`admpcc.runs`.
* :mod:`.tables`, :mod:`.analysis`: tables and the written analysis from the summaries.
* :mod:`.pipeline`: :func:`reproduce`, which ties them into ``report.md``.
"""

from .._lazy import lazy

_EXPORTS = {"reproduce": "pipeline"}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy(globals(), _EXPORTS)
