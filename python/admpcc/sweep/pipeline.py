"""``admpcc sweep``: plan the races, run them, write the table and the montage.

Writes into ``OUT``: ``runs/KEY/`` (each race: ``summary.json``, ``run.mcap``), ``sweep.csv`` and
``sweep.md`` (:mod:`.table`) and ``montage.png`` (:mod:`.montage`). Every number of the table is
read from the races' ``summary.json``; a second run with the same settings reuses the finished
races and only runs the others.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..runlog import read_log
from . import table
from .montage import montage_png
from .plan import SweepSpec, plan_sweep
from .runner import run_sweep


@dataclass(frozen=True)
class SweepResult:
    """What a sweep wrote: its plan, the table's rows (:data:`~.table.COLUMNS`) and the files."""

    plan: list[SweepSpec]
    rows: list[dict]
    csv: Path
    markdown: Path
    montage: Path | None


def _title(plan: list[SweepSpec], rows: list[dict]) -> str:
    spec = plan[0]
    scale = next((r["scale"] for r in rows if r.get("scale") is not None), spec.scale)
    laps = next((r["laps"] for r in rows if r.get("laps") is not None), spec.laps)
    scenario = Path(spec.scenario).name
    where = f" x {scale:g}" if scale is not None else ""
    extra = "".join([", seeded zone layouts" if spec.zones is not None else "",
                     f", grip {spec.grip}" if spec.grip is not None else "",
                     ", against the wall clock" if spec.realtime else ""])
    return (f"Sweep: {spec.controller} on {len({s.track for s in plan})} track(s), scenario {scenario}{where}, "
            f"{laps if laps is not None else '?'} lap(s){extra}")


def _montage(plan: list[SweepSpec], results: dict, out: Path, title: str) -> Path | None:
    panels: dict[str, list] = {}
    for spec in plan:
        log_path = out / "runs" / spec.key / "run.mcap"
        log = read_log(log_path) if log_path.is_file() else None
        panels.setdefault(spec.track, []).append((spec.solver, log, results.get(spec.key)))
    if not any(log is not None for runs in panels.values() for _, log, _ in runs):
        return None
    return montage_png(panels, out / "montage.png", title=title)


def sweep(tracks, controller: str = "mpcc", scenario: str = "single-surface", solvers=(None,),
          scale: float | None = None, laps: int | None = None, model: str | None = None,
          out="runs/sweep", executor: str = "dask", workers: int | None = None, scheduler: str | None = None,
          slurm=None, progress: bool = True, zones_seed: int | None = None,
          grip: str | None = None, realtime: bool = False) -> SweepResult:
    """The same race on each of ``tracks`` (names, CSV paths or ``"all"``) with each solver of
    ``solvers`` (``None``: the scenario's); ``scale`` and ``laps`` default to the scenario's.
    ``zones_seed``, ``grip`` and ``realtime`` as for :func:`~.plan.plan_sweep`. The executor arguments are
    :func:`admpcc.executors.make_executor`'s."""
    out = Path(out)
    plan = plan_sweep(tracks, controller, scenario, solvers, scale, laps, model, zones_seed=zones_seed, grip=grip,
                      realtime=realtime)
    out.mkdir(parents=True, exist_ok=True)
    results = run_sweep(plan, out, executor, workers, scheduler, slurm, progress)
    rows = table.table_rows(plan, results)
    title = _title(plan, rows)
    csv_path = table.write_table_csv(rows, out / "sweep.csv")
    md_path = out / "sweep.md"
    montage = _montage(plan, results, out, title)
    text = table.markdown(rows, title)
    if montage is not None:
        text += f"\n![trajectories, one panel per track]({montage.name})\n"
    md_path.write_text(text)
    return SweepResult(plan, rows, csv_path, md_path, montage)
