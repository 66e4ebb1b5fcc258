"""Labels per second: the same states labelled in process and on a two-worker local Dask cluster.

The states are ``n`` states of the paper scenario's laps at two frictions (collected first, not
timed); each executor labels all of them with the default settings (``H = 100``, 10 rollouts,
the validation rollouts), in one run, one after the other. ``identical``: both gave the same
rows. On a machine with fewer cores than workers the ratio shows the scheduling overhead, not a
speed-up.

    run() -> {"serial_labels_per_s", "dask_labels_per_s", "ratio", "workers", "labels", ...}
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from ..diff.check import PAPER_TRACK
from ..labels import collect, generate
from ..labels.store import LabelStore
from ..tracks import resolve_real_track


def run(n: int = 8, workers: int = 2) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        states = Path(tmp) / "states"
        # The paper track as the other benchmarks find it, also where the search path lacks it.
        collect(states, "single-surface", mus=(0.8, 1.2), every=max(1, 2400 // n), progress=False,
                track=str(resolve_real_track(PAPER_TRACK)))
        result, rows = {"labels": n, "workers": workers, "cores": os.cpu_count()}, {}
        for kind in ("serial", "dask"):
            out = Path(tmp) / kind
            started = time.perf_counter()
            generate(states, out, limit=n, executor=kind, workers=workers if kind == "dask" else None,
                     progress=False)
            wall = time.perf_counter() - started
            result[f"{kind}_s"] = round(wall, 2)
            result[f"{kind}_labels_per_s"] = round(n / wall, 4)
            rows[kind] = {r["id"]: {k: v for k, v in r.items() if k != "seconds"}
                          for r in LabelStore(out).table().to_pylist()}
    result["ratio"] = round(result["dask_labels_per_s"] / result["serial_labels_per_s"], 3)
    result["identical"] = rows["serial"] == rows["dask"]
    return result


def format_table(r: dict) -> str:
    return (f"{r['labels']} labels: serial {r['serial_labels_per_s']:.3f} labels/s ({r['serial_s']:.1f} s), "
            f"local Dask cluster of {r['workers']} workers {r['dask_labels_per_s']:.3f} labels/s "
            f"({r['dask_s']:.1f} s, cluster start included): x{r['ratio']:.2f} on {r['cores']} cores; "
            f"rows {'identical' if r['identical'] else 'DIFFER'}")
