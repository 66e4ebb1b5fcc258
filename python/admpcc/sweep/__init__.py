"""The same race on many tracks (``admpcc sweep``): which circuits a controller finishes, and why
it crashes where it does not.

* :mod:`.plan`: the races (track x solver) of a sweep, ``all`` tracks resolved up front.
* :mod:`.runner`: the races on an executor, resumable (``OUT/runs/KEY/summary.json``).
* :mod:`.table`: ``sweep.csv`` and ``sweep.md`` from the races' summaries.
* :mod:`.montage`: ``montage.png``, one panel per track.
* :mod:`.pipeline`: :func:`sweep`, which ties them together.
"""

from .._lazy import lazy

_EXPORTS = {"run_spec": "..runs", "scenario_of": "..runs", "montage_png": "montage", "SweepResult": "pipeline",
            "sweep": "pipeline", "ALL": "plan", "SweepSpec": "plan", "plan_sweep": "plan", "resolve_tracks": "plan",
            "StaleRunError": "runner", "check_resumable": "runner", "run_sweep": "runner", "COLUMNS": "table",
            "markdown": "table", "table_rows": "table", "write_table_csv": "table"}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy(globals(), _EXPORTS)
