"""Running the races of a plan on an executor (:mod:`admpcc.executors`), resumably.

Each race writes ``OUT/runs/KEY/summary.json`` (and, with ``log``, ``run.mcap`` and the race's
plots); a race whose ``summary.json`` exists is not run again, so an interrupted reproduction
continues where it stopped.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path


def run_spec(spec: dict, out_root: str) -> dict:
    """One race of the plan (in any process); its summary, with the spec under ``"spec"``."""
    from ..race import run_race
    from ..scenarios import SurfaceZone, load_scenario

    folder = Path(out_root) / "runs" / spec["key"]
    done = folder / "summary.json"
    if done.is_file():
        return json.loads(done.read_text())
    s = load_scenario(spec["scenario"])
    changes = {"laps": spec["laps"], "controller": dataclasses.replace(s.controller, solver=spec["solver"],
                                                                      model=spec["model"])}
    if spec["zones"] is not None:
        changes["zones"] = tuple(SurfaceZone(a, b, mu) for a, b, mu in spec["zones"])
    s = dataclasses.replace(s, **changes)
    folder.mkdir(parents=True, exist_ok=True)
    summary, *_ = run_race(s, spec["controller"], progress=False,
                           log_path=folder / "run.mcap" if spec["log"] else None)
    summary = {**summary, "solver": spec["solver"], "spec": spec}
    if spec["log"]:
        from ..plots import race_plots
        from ..runlog import read_log

        race_plots(read_log(folder / "run.mcap"), folder)
    part = folder / ".summary.json.part"
    part.write_text(json.dumps(summary, indent=2) + "\n")
    part.replace(done)
    return summary


def run_plan(plan, out, executor: str = "serial", workers=None, scheduler=None, slurm=None,
             progress: bool = True) -> dict:
    """Every race of ``plan`` (a list of :class:`admpcc.reproduce.plan.RaceSpec`); their
    summaries by key (a race that raised has ``{"error": ...}``)."""
    from tqdm import tqdm

    from ..executors import TaskError, make_executor

    runner = make_executor(executor, workers, scheduler, slurm)
    results = {}
    bar = tqdm(total=len(plan), desc="races", unit="race", disable=not progress, file=sys.stderr)
    try:
        items = [(spec.key, spec.to_dict()) for spec in plan]
        for key, summary in runner.map(run_spec, items, str(out), in_flight=runner.workers):
            results[key] = {"error": summary.why} if isinstance(summary, TaskError) else summary
            bar.update(1)
            bar.set_postfix(crashed=sum(bool(r.get("crashed")) for r in results.values()), refresh=False)
    finally:
        bar.close()
        runner.close()
    return results
