"""Labels at scale (admpcc.labels): serial and Dask agree, runs resume after SIGKILL, a killed
worker costs nothing, bad input is refused before anything is written, SLURM job scripts."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from admpcc.executors import ExecutorError, slurm_cluster
from admpcc.labels import LabelError, LabelSettings, generate, info
from admpcc.labels.store import LabelStore

SMALL = LabelSettings(H=10, iters=2)


@pytest.fixture(scope="module")
def states(small_states):
    return small_states


@pytest.fixture(scope="module")
def serial_set(small_labels):
    return small_labels


@pytest.fixture(scope="module")
def serial(serial_set):
    return _rows(serial_set)


def _rows(folder) -> dict:
    return {r["id"]: r for r in LabelStore(folder).table().to_pylist()}


def _assert_same(a: dict, b: dict) -> None:
    assert sorted(a) == sorted(b)
    for key, row in a.items():
        for column, value in row.items():
            other = b[key][column]
            if column == "seconds":
                continue
            if isinstance(value, float):
                assert other == pytest.approx(value, rel=0, abs=1e-12), (key, column)
            else:
                assert other == value, (key, column)


def test_rows_are_complete_and_validated(serial, serial_set):
    assert len(serial) >= 8 and all(r["status"] == "ok" for r in serial.values())
    for r in serial.values():
        assert r["q_v"] > 0
        # An accepted candidate lowered the loss; without one, the best is the first rollout's.
        assert r["l_best"] < r["l_first"] if r["accepted"] > 0 else r["l_best"] == r["l_first"]
        assert r["val_q_progress_2H"] > r["val_q_progress_H"] > 0 and r["val_q0_progress_2H"] > 0
        assert r["f_vx"] == r["vx"] and r["f_theta"] == r["theta"]
    summary = info(serial_set)
    assert summary["complete"] and summary["rows"] == len(serial) and summary["failed"] == 0
    assert summary["mu"] == [0.8, 1.2]


def test_a_labels_first_loss_is_the_closed_loop_cost_of_q0(states, serial):
    """Recomputed apart from the label pipeline: the first rollout at Q0 from the label's state,
    with the label's MPCC, gives the row's l_first."""
    from admpcc.defaults import Q0
    from admpcc.labels.pipeline import prepare
    from admpcc.labels.task import _diff_mpcc

    _, _, problem, _ = prepare(states, SMALL)
    diff = _diff_mpcc(problem, dataclasses.asdict(SMALL))
    for r in list(serial.values())[:3]:
        x = np.array([r[n] for n in ("X", "Y", "phi", "vx", "vy", "r", "delta")])
        eta = np.array([r[f"eta_{n}"] for n in ("Dr", "Cr", "Br", "Df", "Cf", "Bf", "Ca")])
        loss = diff.rollout(x, r["theta"], eta, Q0, H=SMALL.H, gradient=False, tol=SMALL.tol).loss
        assert loss == pytest.approx(r["l_first"], rel=1e-9)


def test_serial_and_local_cluster_give_the_same_rows(states, serial, tmp_path):
    generate(states, tmp_path / "dask", settings=SMALL, executor="dask", workers=2, progress=False)
    _assert_same(serial, _rows(tmp_path / "dask"))


def _generate_cli(states, out, *extra):
    return [sys.executable, "-m", "admpcc.cli", "labels", "generate", str(states), "--out", str(out), "--H", "10",
            "--iters", "2", "--quiet", *extra]


def test_killed_run_resumes_without_loss_or_duplicates(states, serial, tmp_path):
    out = tmp_path / "killed"
    proc = subprocess.Popen(_generate_cli(states, out, "--part-rows", "2"), stdout=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while not list((out / "parts").glob("part-*.parquet")) and time.monotonic() < deadline:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = len(LabelStore(out).table(columns=["id"]))
    assert 0 < before < len(serial)
    killed = LabelStore(out).manifest()["runs"]
    # The record follows each part, so a kill between the two can leave it one part behind.
    assert len(killed) == 1 and killed[0]["finished"] is None
    assert killed[0]["labels"] <= before
    assert subprocess.run(_generate_cli(states, out), stdout=subprocess.DEVNULL).returncode == 0
    ids = LabelStore(out).table(columns=["id"]).column("id").to_pylist()
    assert len(ids) == len(set(ids)) == len(serial)
    _assert_same(serial, _rows(out))
    runs = LabelStore(out).manifest()["runs"]
    assert [r["finished"] is None for r in runs] == [True, False]
    assert runs[1]["labels"] == len(serial) - before


def test_a_killed_dask_worker_costs_no_label(states, serial, tmp_path):
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None) as cluster, \
            Client(cluster) as client:
        pids = list(client.run(os.getpid).values())
        out = tmp_path / "worker"

        def kill_one():
            while not list((out / "parts").glob("part-*.parquet")):
                time.sleep(0.02)
            os.kill(pids[0], signal.SIGKILL)

        killer = threading.Thread(target=kill_one, daemon=True)
        killer.start()
        generate(states, out, settings=SMALL, executor="dask", scheduler=cluster.scheduler_address, part_rows=1,
                 progress=False)
        killer.join(timeout=1)
        assert not killer.is_alive()
    rows = _rows(out)
    assert sorted(rows) == sorted(serial) and all(r["status"] == "ok" for r in rows.values())


def _nothing_written(folder: Path) -> bool:
    return not (folder / "parts").exists() or not list((folder / "parts").iterdir())


def test_bad_input_is_a_clear_error_and_writes_nothing(states, tmp_path):
    with pytest.raises(LabelError, match="states.parquet: not found"):
        generate(tmp_path / "nowhere", tmp_path / "a", settings=SMALL, progress=False)
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "manifest.json").write_text((states / "manifest.json").read_text())
    (broken / "states.parquet").write_bytes(b"PAR1 not really")
    with pytest.raises(LabelError, match="cannot read the states"):
        generate(broken, tmp_path / "b", settings=SMALL, progress=False)
    with pytest.raises(LabelError, match="unknown executor 'ray'"):
        generate(states, tmp_path / "c", settings=SMALL, executor="ray", progress=False)
    with pytest.raises(LabelError, match="cannot reach the Dask scheduler at tcp://127.0.0.1:9"):
        generate(states, tmp_path / "d", settings=SMALL, executor="dask", scheduler="tcp://127.0.0.1:9",
                 progress=False)
    for name in "abcd":
        assert _nothing_written(tmp_path / name)
    generate(states, tmp_path / "e", settings=SMALL, limit=1, progress=False)
    with pytest.raises(LabelError, match=r"settings hash .* \(H 10 -> 12\)"):
        generate(states, tmp_path / "e", settings=LabelSettings(H=12, iters=2), progress=False)
    assert len(LabelStore(tmp_path / "e").table()) == 1
    manifest = json.loads((tmp_path / "e" / "manifest.json").read_text())
    manifest["mpcc"]["r_accel"] = 50.0
    (tmp_path / "e" / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(LabelError, match=r"MPCC configured otherwise \(r_accel changed"):
        generate(states, tmp_path / "e", settings=SMALL, progress=False)
    with pytest.raises(LabelError, match="--stride"):
        generate(states, tmp_path / "f", settings=SMALL, stride=0, progress=False)


def test_cli_reports_errors_and_info(states, tmp_path):
    from admpcc import cli

    assert cli.main(["labels", "generate", str(tmp_path / "none"), "--out", str(tmp_path / "x")]) == 2
    generate(states, tmp_path / "set", settings=SMALL, limit=2, progress=False)
    summary = subprocess.run([sys.executable, "-m", "admpcc.cli", "labels", "info", str(tmp_path / "set"), "--json"],
                             capture_output=True, text=True, check=True).stdout
    got = json.loads(summary)
    assert {k: got[k] for k in ("rows", "ok", "failed", "complete")} == {"rows": 2, "ok": 2, "failed": 0,
                                                                         "complete": True}


def test_slurm_job_script_from_toml(tmp_path):
    conf = tmp_path / "slurm.toml"
    conf.write_text('[slurm]\ncores = 4\nmemory = "8GB"\nwalltime = "02:00:00"\nqueue = "short"\n'
                    'account = "racing"\njob_script_prologue = ["module load python/3.11"]\nhost = "127.0.0.1"\n')
    cluster = slurm_cluster(conf)
    try:
        script = cluster.job_script()
    finally:
        cluster.close()
    for line in ("#SBATCH -p short", "#SBATCH -A racing", "#SBATCH -n 1", "#SBATCH --cpus-per-task=4",
                 "#SBATCH -t 02:00:00", "module load python/3.11", "export OMP_NUM_THREADS=1"):
        assert line in script
    assert "--nworkers 4" in script and "--nthreads 1" in script
    conf.write_text('[slurm]\ncores = 4\nmemory = "8GB"\n')
    with pytest.raises(ExecutorError, match="slurm.walltime is missing"):
        slurm_cluster(conf)
    conf.write_text('[slurm]\ncores = 4\nmemory = "8GB"\nwalltime = "1:00:00"\ngpus = 1\n')
    with pytest.raises(ExecutorError, match="unknown key slurm.gpus"):
        slurm_cluster(conf)


def test_labels_are_finite_where_ok(serial):
    for r in serial.values():
        assert np.all(np.isfinite([r["q_c"], r["q_l"], r["q_v"], r["l_best"]]))
