"""Diff-MPCC labels for PaIML (SPEC §7): states from closed-loop laps, Algorithm 1 at each.

* :mod:`.states`: the states (``admpcc labels collect``).
* :mod:`.pipeline`: the labels, resumable, on any executor (``admpcc labels generate``, ``info``).
* :mod:`.task`: one label and its validation on the real closed loop.
* the executors (serial, a local Dask cluster, an existing one, SLURM) are :mod:`admpcc.executors`.
* :mod:`.store`, :mod:`.schema`, :mod:`.settings`: the set on disk, its columns, its settings.

The names below load their modules on first use, so that the command line's parser does not
import CasADi or Dask.
"""

from .._lazy import lazy

_EXPORTS = {"PAPER_MUS": "states", "collect": "states", "read_states": "states", "generate": "pipeline",
            "info": "pipeline", "LabelError": "settings", "LabelSettings": "settings"}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy(globals(), _EXPORTS)
