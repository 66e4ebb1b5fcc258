"""``admpcc labels generate``: Algorithm 1 at every planned state, resumable, on any executor.

The plan is every ``stride``-th state of a states folder (:mod:`admpcc.labels.states`), the
first ``limit`` of them. Rows are written as they finish, in part files that appear atomically
(:mod:`admpcc.labels.store`), every ``part_rows`` rows or ``part_seconds`` seconds, and when the
run ends or is interrupted. Running the same command again skips the ids already done; a label
set made with other settings (another settings hash) is refused. Everything that can be checked
before the first label (the states, the settings, the executor, the scheduler) is checked before
anything is written.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from pathlib import Path

from tqdm import tqdm

from ..executors import ExecutorError, TaskError, make_executor
from ..mpcc.identity import UNRECORDED, nlp_identity
from ..mpcc.settings import MPCCConfig
from ..provenance import code_version, machine, now
from ..settings import from_dict
from ..tracks import read_track_csv, resolve_track
from .schema import complete_row
from .settings import LabelError, LabelSettings, problem_spec, settings_hash
from .states import read_states, states_scenario
from .store import LabelStore
from .task import label


def plan(table, stride: int = 1, limit: int | None = None) -> list[dict]:
    """The planned states: every ``stride``-th row of the states table, the first ``limit``."""
    if stride < 1 or (limit is not None and limit < 1):
        raise LabelError(f"--stride and --limit must be >= 1, got {stride} and {limit}")
    rows = table.to_pylist()[::stride]
    return rows if limit is None else rows[:limit]


def prepare(states_dir, settings: LabelSettings):
    """``(states manifest, states table, problem, settings hash)`` of a states folder."""
    manifest, table = read_states(states_dir)
    scenario = states_scenario(manifest)
    try:
        xy, w_right, w_left = read_track_csv(resolve_track(scenario.track))
    except LookupError as e:
        raise LabelError(f"the states' track: {e}") from None
    problem = problem_spec(scenario, (xy[:, 0], xy[:, 1], w_right, w_left), settings)
    return manifest, table, problem, settings_hash(settings, problem)


def _check_manifest(store: LabelStore, digest: str, settings: LabelSettings, mpcc: dict,
                    identity: str) -> dict | None:
    old = store.manifest()
    if old is not None and old.get("settings_hash") != digest:
        diffs = [f"{k} {old.get('settings', {}).get(k)!r} -> {v!r}"
                 for k, v in dataclasses.asdict(settings).items() if old.get("settings", {}).get(k) != v]
        raise LabelError(f"{store.path} holds labels made with settings hash {old.get('settings_hash')}, "
                         f"these settings give {digest} ({', '.join(diffs) or 'the problem or the code constants differ'});"
                         " use another --out, or the settings of that set")
    if old is not None and old.get("mpcc") not in (None, mpcc):
        changed = sorted(k for k in mpcc if old["mpcc"].get(k) != mpcc[k])
        raise LabelError(f"{store.path} holds labels of an MPCC configured otherwise ({', '.join(changed)} changed "
                         "since): its labels would not be this code's; use another --out")
    if old is not None and old.get("mpcc_identity", UNRECORDED) != identity:
        raise LabelError(f"{store.path} holds labels of MPCC {old.get('mpcc_identity', UNRECORDED)}, and this code's "
                         f"MPCC of the same settings is {identity} (its formulation changed since): its labels "
                         "would not be this code's; use another --out")
    return old


def generate(states_dir, out, *, settings: LabelSettings = LabelSettings(), stride: int = 1,
             limit: int | None = None, executor: str = "serial", workers: int | None = None,
             scheduler: str | None = None, slurm=None, part_rows: int = 25, part_seconds: float = 300.0,
             progress: bool = True) -> dict:
    """Label the planned states of ``states_dir`` into ``out`` (module docstring); returns
    :func:`info` of the set after the run."""
    states_manifest, table, problem, digest = prepare(states_dir, settings)
    todo_all = plan(table, stride, limit)
    store = LabelStore(out)
    mpcc = problem["mpcc"]  # every setting of the MPCC whose labels these are, defaults included
    identity = nlp_identity(from_dict(MPCCConfig, mpcc))
    old = _check_manifest(store, digest, settings, mpcc, identity)
    store.lock()
    try:
        done = store.done_ids()
        todo = [s for s in todo_all if s["id"] not in done]
        try:
            runner = make_executor(executor, workers, scheduler, slurm)
        except ExecutorError as e:
            raise LabelError(str(e)) from None
        try:
            manifest = old or {"kind": "admpcc labels", "settings": dataclasses.asdict(settings),
                               "settings_hash": digest, "states": {"path": None,
                                                                   "settings_hash": states_manifest["settings_hash"],
                                                                   "scenario": states_manifest["scenario"]},
                               "runs": []}
            # Relative to the label set, so that a clone elsewhere reads where its states are.
            manifest["states"]["path"] = os.path.relpath(Path(states_dir).resolve(), store.path.resolve())
            manifest["plan"] = {"stride": stride, "limit": limit, "ids": [s["id"] for s in todo_all]}
            manifest["mpcc"], manifest["mpcc_identity"] = mpcc, identity
            # The run is recorded before its first label and brought up to date with every part, so a
            # run that is killed keeps its machine, wall time and count ("finished" stays null).
            run = {"started": now(), "finished": None, "code_version": code_version(), "machine": machine(),
                   "executor": runner.description, "workers": runner.workers, "planned": len(todo),
                   "wall_s": 0.0, "labels": 0, "failed": 0}
            manifest["runs"].append(run)
            store.write_manifest(manifest)
            started = time.perf_counter()

            def record(written: int, failures: int) -> None:
                run.update({"wall_s": round(time.perf_counter() - started, 1), "labels": written,
                            "failed": failures})
                store.write_manifest(manifest)

            _run(runner, store, todo, problem, settings, digest, part_rows, part_seconds,
                 progress, len(todo_all), len(todo_all) - len(todo), record)
        finally:
            runner.close()
        run["finished"] = now()
        store.write_manifest(manifest)
    finally:
        store.unlock()
    return info(out)


def _run(runner, store, todo, problem, settings, digest, part_rows, part_seconds, progress, total, done, record):
    items = [(s["id"], s) for s in todo]
    buffer, written, failures, last = [], 0, 0, time.monotonic()
    bar = tqdm(total=total, initial=done, desc="labels", unit="label", disable=not progress, file=sys.stderr,
               mininterval=1.0, smoothing=0.05)
    try:
        for key, row in runner.map(label, items, problem, dataclasses.asdict(settings), digest):
            if isinstance(row, TaskError):
                row = _failed_row(next(s for s in todo if s["id"] == key), row.why, digest)
            failures += row["status"] != "ok"
            buffer.append(row)
            bar.update(1)
            bar.set_postfix(failed=failures, refresh=False)
            if len(buffer) >= part_rows or time.monotonic() - last > part_seconds:
                store.write_part(buffer)
                written, buffer, last = written + len(buffer), [], time.monotonic()
                record(written, failures)
    finally:
        store.write_part(buffer)  # also when interrupted: the finished rows are kept
        written += len(buffer)
        record(written, failures)
        bar.close()


def _failed_row(state: dict, why: str, digest: str) -> dict:
    return complete_row({"id": state["id"], "mu": state["mu"], "theta": state["theta"],
                         "status": "failed", "reason": why[:300], "settings_hash": digest, "valid": False})


def info(labels_dir) -> dict:
    """``{"rows", "ok", "failed", "mu", "seconds_total", "complete"}`` of a label set, with the
    wall hours of its runs and the number of planned ids."""
    store = LabelStore(labels_dir)
    manifest = store.manifest()
    if manifest is None:
        raise LabelError(f"{store.path}: no label set here (no {store.path / 'manifest.json'})")
    t = store.table(columns=["id", "mu", "status", "seconds"])
    rows = 0 if t is None else t.num_rows
    status = [] if t is None else t.column("status").to_pylist()
    mus = [] if t is None else sorted(set(t.column("mu").to_pylist()))
    ids = set() if t is None else set(t.column("id").to_pylist())
    seconds = 0.0 if t is None else float(sum(v or 0.0 for v in t.column("seconds").to_pylist()))
    planned = manifest.get("plan", {}).get("ids")
    return {"rows": rows, "ok": status.count("ok"), "failed": rows - status.count("ok"), "mu": mus,
            "seconds_total": round(seconds, 1), "complete": planned is not None and set(planned) <= ids,
            "unique_ids": len(ids), "planned": None if planned is None else len(planned),
            "wall_hours": round(sum(r.get("wall_s", 0.0) for r in manifest.get("runs", [])) / 3600, 3)}
