"""``admpcc tune``: the best constant weights (and envelope share) of ``mpcc`` and ``a-mpcc``,
found by Bayesian optimisation over races, as the baseline the learned controllers must beat.

* :mod:`.study`: the parameters, the cost of a trial's races, the resumable Optuna study.
* :mod:`.result`: ``best.toml`` (a settings file a scenario names), ``study.json``, the plot.
* :mod:`.cli`: ``admpcc tune run`` and ``admpcc tune info``.
"""

from .._lazy import lazy

_EXPORTS = {"StudySpec": "study", "TuneError": "study", "run_study": "study", "race_cost": "study",
            "write_result": "result", "info": "result"}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy(globals(), _EXPORTS)
