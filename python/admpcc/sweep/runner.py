"""Running a sweep's races (:mod:`admpcc.runs`), resumably: a race whose ``summary.json`` exists
is not run again, and one that was made with other settings than the plan's is refused before
anything runs, so a folder never mixes two sweeps.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..runs import run_all
from .plan import SweepSpec


class StaleRunError(ValueError):
    """``OUT/runs/KEY`` holds a race made with other settings than the plan's."""


def check_resumable(plan: list[SweepSpec], out) -> list[str]:
    """The keys of ``plan`` already finished in ``out``; raises :class:`StaleRunError` naming the
    first stored race whose spec differs from the plan's."""
    done = []
    for spec in plan:
        path = Path(out) / "runs" / spec.key / "summary.json"
        if not path.is_file():
            continue
        try:
            stored = json.loads(path.read_text()).get("spec", {})
        except (OSError, ValueError) as e:
            raise StaleRunError(f"{path}: unreadable ({e}); delete it to rerun that race") from None
        wanted = spec.to_dict()
        diff = sorted(k for k in wanted if stored.get(k) != wanted[k])
        if diff:
            shown = ", ".join(f"{k} {stored.get(k)!r} (now {wanted[k]!r})" for k in diff)
            raise StaleRunError(f"{path.parent} was raced with other settings: {shown}; "
                                "use another --out or delete that folder")
        done.append(spec.key)
    return done


def run_sweep(plan: list[SweepSpec], out, executor: str = "dask", workers: int | None = None,
              scheduler: str | None = None, slurm=None, progress: bool = True) -> dict:
    """Every race of ``plan`` (:func:`admpcc.runs.run_all`); their summaries by key. Checks the
    folder first (:func:`check_resumable`)."""

    check_resumable(plan, out)
    return run_all([spec.to_dict() for spec in plan], Path(out), executor, workers, scheduler, slurm, progress)
