"""Many independent races on an executor (:mod:`admpcc.executors`), each in its own folder.

A race is a spec (a dict): ``key`` (its folder ``OUT/runs/KEY``), ``scenario`` (a built-in name
or a TOML path), ``controller``, ``solver``, and where given ``track``, ``scale``, ``laps``,
``zones`` ((start_m, end_m, mu) replacing the scenario's), ``model`` (the learned controllers'
PaIML model folder); ``log`` writes ``run.mcap`` and ``plots`` the race's figures beside it. The
summary is written last and atomically, so a race whose ``summary.json`` exists is finished and
is not run again: an interrupted ``admpcc reproduce`` or ``admpcc sweep`` continues where it
stopped. :mod:`admpcc.reproduce` and :mod:`admpcc.sweep` plan the races.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path


def scenario_of(spec: dict):
    """The :class:`admpcc.scenarios.Scenario` of a spec (the module docstring's keys applied as
    ``admpcc race`` applies its options)."""
    from .scenarios import SurfaceZone, load_scenario

    s = load_scenario(spec["scenario"])
    controller = {"solver": spec["solver"], **({"model": spec["model"]} if spec.get("model") else {})}
    changes = {"controller": dataclasses.replace(s.controller, **controller)}
    for key in ("track", "scale", "laps"):
        if spec.get(key) is not None:
            changes[key] = spec[key]
    if spec.get("zones") is not None:
        changes["zones"] = tuple(SurfaceZone(a, b, mu) for a, b, mu in spec["zones"])
    return dataclasses.replace(s, **changes)


def run_spec(spec: dict, out_root: str) -> dict:
    """One race (in any process): its summary, with ``solver`` and the spec under ``"spec"``; a
    finished race's stored summary is returned as it is."""
    from .race import run_race

    folder = Path(out_root) / "runs" / spec["key"]
    done = folder / "summary.json"
    if done.is_file():
        return json.loads(done.read_text())
    folder.mkdir(parents=True, exist_ok=True)
    log = folder / "run.mcap" if spec.get("log", True) else None
    summary, *_ = run_race(scenario_of(spec), spec["controller"], progress=False, log_path=log)
    summary = {**summary, "solver": spec["solver"], "spec": spec}
    if log is not None and spec.get("plots"):
        from .plots import race_plots
        from .runlog import read_log

        race_plots(read_log(log), folder)
    part = folder / ".summary.json.part"
    part.write_text(json.dumps(summary, indent=2) + "\n")
    part.replace(done)
    return summary


def run_all(specs: list[dict], out, executor: str = "dask", workers: int | None = None,
            scheduler: str | None = None, slurm=None, progress: bool = True) -> dict:
    """Every race of ``specs``, as many at a time as the executor has workers; their summaries by
    key (a race that raised: ``{"error": why}``)."""
    from tqdm import tqdm

    from .executors import TaskError, make_executor

    runner = make_executor(executor, workers, scheduler, slurm)
    results: dict = {}
    bar = tqdm(total=len(specs), desc="races", unit="race", disable=not progress, file=sys.stderr)
    try:
        items = [(spec["key"], spec) for spec in specs]
        for key, summary in runner.map(run_spec, items, str(out), in_flight=runner.workers):
            results[key] = {"error": summary.why} if isinstance(summary, TaskError) else summary
            bar.update(1)
            bar.set_postfix(crashed=sum(bool(r.get("crashed")) for r in results.values()), refresh=False)
    finally:
        bar.close()
        runner.close()
    return results
