"""Many independent races on an executor (:mod:`admpcc.executors`), each in its own folder.

A race is a spec (a dict): ``key`` (its folder ``OUT/runs/KEY``), ``scenario`` (a built-in name
or a TOML path), ``controller``, ``solver``, and where given ``track``, ``scale``, ``laps``,
``zones`` ((start_m, end_m, mu) replacing the scenario's), ``model`` (the learned controllers'
PaIML model folder), ``grip`` and ``mhe_prior`` (the adaptive controllers' friction map and MHE
prior centre), ``changes`` (dotted scenario keys and their values, :meth:`Scenario.with_changes`);
``log`` writes ``run.mcap`` and ``plots`` the race's figures beside it; ``realtime`` runs the
plant against the wall clock. The
summary is written last and atomically, so a race whose ``summary.json`` exists is finished and
is not run again: an interrupted ``admpcc reproduce`` or ``admpcc sweep`` continues where it
stopped. :mod:`admpcc.reproduce` and :mod:`admpcc.sweep` plan the races.

With a time limit a race runs in a child process (``python -m admpcc.runs``) that is stopped when
the limit passes: a solver call that never returns (FATROP's restoration phase has been seen to
loop without end from a car standing at full lock) then costs one race, not the whole run. A
stopped race has no ``summary.json``: it is reported as unfinished and tried again on the next run.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

from tqdm import tqdm

from .defaults import RACE_TIMEOUT_S
from .executors import TaskError, make_executor
from .plots import race_plots
from .race import run_race
from .runlog import read_log
from .scenarios import OVERRIDES, load_with


class RaceTimeout(RuntimeError):
    """A race stopped at its time limit."""


def scenario_of(spec: dict):
    """The :class:`admpcc.scenarios.Scenario` of a spec (the module docstring's keys applied as
    ``admpcc race`` applies its options)."""
    scenario = load_with(spec["scenario"], **{k: spec.get(k) for k in OVERRIDES})
    return scenario.with_changes(spec["changes"]) if spec.get("changes") else scenario


def run_spec(spec: dict, out_root: str, timeout_per_lap_s: float | None = None) -> dict:
    """One race (in any process): its summary, with ``solver`` and the spec under ``"spec"``; a
    finished race's stored summary is returned as it is. With ``timeout_per_lap_s`` the race runs
    in a child process and raises :class:`RaceTimeout` after that many seconds per lap."""
    folder = Path(out_root) / "runs" / spec["key"]
    done = folder / "summary.json"
    if done.is_file():
        return json.loads(done.read_text())
    if not timeout_per_lap_s:
        return _race(spec, folder)
    limit = timeout_per_lap_s * scenario_of(spec).laps  # a sweep's spec leaves the laps to its scenario
    try:
        child = subprocess.run([sys.executable, "-m", "admpcc.runs", out_root, str(os.getpid())],
                               input=json.dumps(spec), capture_output=True, text=True, timeout=limit)
    except subprocess.TimeoutExpired:
        raise RaceTimeout(f"stopped after {limit:.0f} s of wall time ({timeout_per_lap_s:.0f} s per lap), "
                          "before it finished; a solver call that does not return is the usual cause") from None
    if child.returncode != 0:
        lines = child.stderr.strip().splitlines()
        raise RuntimeError(lines[-1] if lines else f"the race's process exited with {child.returncode}")
    return json.loads(done.read_text())


def _race(spec: dict, folder: Path) -> dict:
    done = folder / "summary.json"
    folder.mkdir(parents=True, exist_ok=True)
    log = folder / "run.mcap" if spec.get("log", True) else None
    summary, *_ = run_race(scenario_of(spec), spec["controller"], progress=False, log_path=log,
                           realtime=bool(spec.get("realtime")))
    summary = {**summary, "solver": spec["solver"], "spec": spec}
    if log is not None and spec.get("plots"):

        race_plots(read_log(log), folder)
    part = folder / ".summary.json.part"
    part.write_text(json.dumps(summary, indent=2) + "\n")
    part.replace(done)
    return summary


def run_all(specs: list[dict], out, executor: str = "dask", workers: int | None = None,
            scheduler: str | None = None, slurm=None, progress: bool = True,
            timeout_per_lap_s: float | None = RACE_TIMEOUT_S, runner=None) -> dict:
    """Every race of ``specs``, as many at a time as the executor has workers; their summaries by
    key (a race that raised or was stopped at its time limit: ``{"error": why}``). ``None`` or 0
    for ``timeout_per_lap_s``: no limit, each race in the worker's own process. ``runner``: an
    executor of :func:`admpcc.executors.make_executor` to use (and leave open) instead of making
    one from ``executor`` and the rest, for callers that race again and again (a tuning study)."""
    own = runner is None
    runner = make_executor(executor, workers, scheduler, slurm) if own else runner
    results: dict = {}
    bar = tqdm(total=len(specs), desc="races", unit="race", disable=not progress, file=sys.stderr)
    try:
        items = [(spec["key"], spec) for spec in specs]
        for key, summary in runner.map(run_spec, items, str(out), timeout_per_lap_s, in_flight=runner.workers):
            results[key] = {"error": summary.why} if isinstance(summary, TaskError) else summary
            bar.update(1)
            bar.set_postfix(failed=sum(r.get("outcome", "completed") != "completed" or "error" in r
                                       for r in results.values()), refresh=False)
    finally:
        bar.close()
        if own:
            runner.close()
    return results


def _end_with_parent(parent: int) -> None:
    """Linux: this process is killed when its parent dies, so that a race whose worker was killed
    (and is rerun elsewhere) does not go on writing into the same folder."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent was already gone
        os._exit(1)


if __name__ == "__main__":  # one race in a child process of run_spec: the spec as JSON on stdin
    _end_with_parent(int(sys.argv[2]))
    spec = json.loads(sys.stdin.read())
    _race(spec, Path(sys.argv[1]) / "runs" / spec["key"])
