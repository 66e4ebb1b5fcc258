"""The same race on many tracks (``admpcc sweep``): which circuits a controller finishes, and why
it crashes where it does not.

* :mod:`.plan`: the races (track x solver) of a sweep, ``all`` tracks resolved up front.
* :mod:`.runner`: the races on an executor, resumable (``OUT/runs/KEY/summary.json``).
* :mod:`.table`: ``sweep.csv`` and ``sweep.md`` from the races' summaries.
* :mod:`.montage`: ``montage.png``, one panel per track.
* :mod:`.pipeline`: :func:`sweep`, which ties them together.
"""

from ..runs import run_spec, scenario_of
from .montage import montage_png
from .pipeline import SweepResult, sweep
from .plan import ALL, SweepSpec, plan_sweep, resolve_tracks
from .runner import StaleRunError, check_resumable, run_sweep
from .table import COLUMNS, markdown, table_rows, write_table_csv

__all__ = ["ALL", "COLUMNS", "StaleRunError", "SweepResult", "SweepSpec", "check_resumable", "markdown",
           "montage_png", "plan_sweep", "resolve_tracks", "run_spec", "run_sweep", "scenario_of", "sweep",
           "table_rows", "write_table_csv"]
