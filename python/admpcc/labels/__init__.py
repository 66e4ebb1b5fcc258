"""Diff-MPCC labels for PaIML (SPEC §7): states from closed-loop laps, Algorithm 1 at each.

* :mod:`.states`: the states (``admpcc labels collect``).
* :mod:`.pipeline`: the labels, resumable, on any executor (``admpcc labels generate``, ``info``).
* :mod:`.task`: one label and its validation on the real closed loop.
* the executors (serial, a local Dask cluster, an existing one, SLURM) are :mod:`admpcc.executors`.
* :mod:`.store`, :mod:`.schema`, :mod:`.settings`: the set on disk, its columns, its settings.

The names below load their modules on first use, so that the command line's parser does not
import CasADi or Dask.
"""

import importlib

_EXPORTS = {"PAPER_MUS": "states", "collect": "states", "read_states": "states", "generate": "pipeline",
            "info": "pipeline", "LabelError": "settings", "LabelSettings": "settings"}
__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
