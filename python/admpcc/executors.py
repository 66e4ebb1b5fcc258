"""Where independent tasks run (labels, races): in process, on a local Dask cluster, an existing
one, or SLURM.

Every executor runs ``fn(item, *shared)`` for each ``(key, item)`` and yields ``(key, result)``
as results arrive, in any order, with at most ``in_flight`` tasks submitted at a time. ``fn``
must not raise for an expected failure (a label returns a ``failed`` row instead); a task whose
worker died is rerun elsewhere by Dask, and one that keeps killing workers (or raises) comes back
as :class:`TaskError`.

* ``serial``: in this process.
* ``dask``, no address: a ``distributed.LocalCluster`` of ``workers`` single-threaded worker
  processes on 127.0.0.1 (default: one per core), no dashboard.
* ``dask``, ``scheduler="tcp://host:8786"``: an existing cluster (workers started with
  ``dask worker ADDRESS --nthreads 1``).
* ``dask``, ``slurm=FILE.toml``: ``dask_jobqueue.SLURMCluster`` from the file's ``[slurm]``
  table (``cores``, ``memory``, ``walltime``, ``queue``, ``account``, ``job_script_prologue``,
  ``maximum_jobs`` for the adaptive scaling, ``python``, ``local_directory``,
  ``job_extra_directives``, and ``host``, the scheduler's address where the default is not
  reachable from the nodes), each job running ``cores`` single-threaded workers.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

EXECUTORS = ("serial", "dask")
_SINGLE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
                  "OMP_WAIT_POLICY": "passive"}
SLURM_KEYS = {"cores", "memory", "walltime", "queue", "account", "job_script_prologue", "maximum_jobs",
              "python", "local_directory", "job_extra_directives", "host"}


class ExecutorError(ValueError):
    """An executor that cannot be made as asked: the message says why."""


class TaskError(RuntimeError):
    """A task that raised, or whose workers kept dying: ``key`` and why."""

    def __init__(self, key, why: str):
        super().__init__(f"{key}: {why}")
        self.key, self.why = key, why


class SerialExecutor:
    """In this process, one task after another."""

    workers = 1
    description = "serial"

    def map(self, fn, items, *shared, in_flight: int | None = None):
        for key, item in items:
            try:
                yield key, fn(item, *shared)
            except Exception as e:  # noqa: BLE001  (reported per task, as on Dask)
                yield key, TaskError(key, f"{type(e).__name__}: {e}")

    def close(self) -> None:
        pass


class DaskExecutor:
    """On a Dask cluster (module docstring); ``close`` shuts down what it started."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None, slurm=None,
                 connect_timeout: float = 10.0):
        # Dask only where a Dask executor is made: the serial one runs without loading it.
        from distributed import Client, LocalCluster

        self._cluster = None
        if scheduler:
            try:
                self.client = Client(scheduler, timeout=connect_timeout)
            except (OSError, TimeoutError) as e:
                raise ExecutorError(f"cannot reach the Dask scheduler at {scheduler}: {e}") from None
            self.description = f"dask scheduler {scheduler}"
        elif slurm is not None:
            self._cluster = slurm_cluster(slurm)
            self._cluster.adapt(minimum=0, maximum_jobs=_slurm_table(slurm).get("maximum_jobs", 10))
            self.client = Client(self._cluster)
            self.description = f"dask SLURM ({slurm})"
        else:
            n = workers or os.cpu_count() or 1
            self._cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                         host="127.0.0.1", dashboard_address=None, env=_SINGLE_THREAD)
            self.client = Client(self._cluster)
            self.description = f"dask local cluster, {n} workers"
        self.workers = max(1, len(self.client.scheduler_info(n_workers=-1)["workers"]))

    def map(self, fn, items, *shared, in_flight: int | None = None):
        from distributed import as_completed

        items = iter(items)
        shared = [self.client.scatter(s, broadcast=True) for s in shared]
        limit = in_flight or 2 * max(self.workers, 1)
        # This client's loop, not the process's default client's: with a second client in the process
        # (a notebook's, a test's) the futures' events would bind to the wrong loop once a lost
        # worker makes a finished future wait again.
        keys, pending = {}, as_completed(loop=self.client.loop)
        for key, item in items:
            future = self.client.submit(fn, item, *shared, pure=False)
            keys[future.key] = key
            pending.add(future)
            if pending.count() >= limit:
                break
        for future in pending:
            key = keys.pop(future.key)
            if future.status == "finished":
                yield key, future.result()
            else:
                yield key, TaskError(key, f"{type(future.exception()).__name__}: {future.exception()}")
            future.release()
            nxt = next(items, None)
            if nxt is not None:
                f = self.client.submit(fn, nxt[1], *shared, pure=False)
                keys[f.key] = nxt[0]
                pending.add(f)

    def close(self) -> None:
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def make_executor(kind: str = "serial", workers: int | None = None, scheduler: str | None = None,
                  slurm=None):
    """The executor ``kind`` (``serial`` or ``dask``); a scheduler address or a SLURM file implies Dask."""
    if kind not in EXECUTORS:
        raise ExecutorError(f"unknown executor {kind!r}; choose one of {', '.join(EXECUTORS)}")
    if kind == "serial" and (scheduler or slurm):
        raise ExecutorError("--scheduler and --slurm need --executor dask")
    if workers is not None and workers < 1:
        raise ExecutorError(f"--workers must be >= 1, got {workers}")
    return SerialExecutor() if kind == "serial" else DaskExecutor(workers, scheduler, slurm)


def _slurm_table(path) -> dict:
    try:
        with open(path, "rb") as f:
            table = tomllib.load(f).get("slurm")
    except FileNotFoundError:
        raise ExecutorError(f"{path}: SLURM settings file not found") from None
    except tomllib.TOMLDecodeError as e:
        raise ExecutorError(f"{path}: not valid TOML: {e}") from None
    if not isinstance(table, dict):
        raise ExecutorError(f"{path}: needs a [slurm] table")
    unknown = sorted(set(table) - SLURM_KEYS)
    if unknown:
        raise ExecutorError(f"{path}: unknown key slurm.{unknown[0]} (allowed: {', '.join(sorted(SLURM_KEYS))})")
    for key in ("cores", "memory", "walltime"):
        if key not in table:
            raise ExecutorError(f"{path}: slurm.{key} is missing")
    return table


def slurm_cluster(path):
    """A ``dask_jobqueue.SLURMCluster`` from the ``[slurm]`` table of ``path`` (module docstring);
    its ``job_script()`` is what ``sbatch`` would receive."""
    from dask_jobqueue import SLURMCluster

    t = _slurm_table(path)
    cores = int(t["cores"])
    prologue = [f"export {k}={v}" for k, v in _SINGLE_THREAD.items()] + list(t.get("job_script_prologue", []))
    kwargs = {"cores": cores, "processes": cores, "memory": t["memory"], "walltime": t["walltime"],
              "job_script_prologue": prologue,
              "scheduler_options": {"dashboard_address": None, **({"host": t["host"]} if "host" in t else {})}}
    for key in ("queue", "account", "python", "local_directory", "job_extra_directives"):
        if key in t:
            kwargs[key] = str(Path(t[key]).expanduser()) if key == "local_directory" else t[key]
    return SLURMCluster(**kwargs)
