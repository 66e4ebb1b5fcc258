"""``admpcc tune`` (admpcc.tune): a short study runs, is killed and resumes with every trial
counted once; bad scenarios and storages are clear errors; the result file is a scenario's."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import optuna
import pytest

from admpcc.scenarios import load_scenario
from admpcc.tune.study import StudySpec, TuneError, completed, open_study, race_cost


@pytest.fixture(scope="module")
def oval(tmp_path_factory) -> Path:
    """A 190 m ellipse, one lap from 8 m/s: a race of a few seconds."""
    folder = tmp_path_factory.mktemp("oval")
    a = 2 * np.pi * np.arange(300) / 300
    rows = [f"{40 * np.cos(t):.4f},{20 * np.sin(t):.4f},4.0,4.0" for t in a]
    (folder / "oval.csv").write_text("# x_m,y_m,w_tr_right_m,w_tr_left_m\n" + "\n".join(rows) + "\n")
    (folder / "oval.toml").write_text('track = "oval.csv"\nvx0 = 8.0\nlaps = 1\n[surface]\nmu = 1.2\n')
    return folder / "oval.toml"


_RUN = textwrap.dedent("""
    import sys
    from admpcc.tune.study import StudySpec, run_study
    spec = StudySpec("mpcc", (sys.argv[1],), int(sys.argv[3]))
    run_study(spec, sys.argv[2], progress=False, heartbeat_s=1, grace_s=2)
""")


def _study(out: Path, scenario: Path, trials: int) -> optuna.Study:
    return open_study(StudySpec("mpcc", (str(scenario),), trials), f"sqlite:///{out / 'study.db'}", "admpcc-mpcc",
                      heartbeat_s=1, grace_s=2)


@pytest.mark.slow
def test_a_killed_study_resumes_with_every_trial_counted_once(oval, tmp_path):
    out, trials = tmp_path / "study", 4
    child = subprocess.Popen([sys.executable, "-c", _RUN, str(oval), str(out), str(trials)])
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and child.poll() is None:
        if (out / "study.db").is_file() and len(completed(_study(out, oval, trials))) >= 1:
            break
        time.sleep(0.2)
    time.sleep(0.5)  # into the next trial
    os.kill(child.pid, signal.SIGKILL)
    child.wait()
    before = _study(out, oval, trials)
    done_before = len(completed(before))
    assert 1 <= done_before < trials
    time.sleep(3)  # past the grace period: the killed trial is taken for dead
    resumed = subprocess.run([sys.executable, "-c", _RUN, str(oval), str(out), str(trials)], timeout=300)
    assert resumed.returncode == 0
    study = _study(out, oval, trials)
    done = completed(study)
    assert len(done) == trials and [t.number for t in done] == sorted({t.number for t in done})
    states = [t.state for t in study.get_trials()]
    assert states.count(optuna.trial.TrialState.RUNNING) == 0
    assert states.count(optuna.trial.TrialState.FAIL) <= 1  # the one the kill stopped, retried
    first = {t.number: t.params for t in before.get_trials(states=(optuna.trial.TrialState.COMPLETE,))}
    assert all(study.trials[n].params == p for n, p in first.items())  # what was done stays done


def test_bad_scenarios_and_storages_are_clear_errors(oval, tmp_path):
    with pytest.raises(TuneError, match="unknown scenario 'nosuch'"):
        StudySpec("mpcc", ("nosuch",), 2).check()
    with pytest.raises(TuneError, match="--controller: tunes the constant-weight controllers"):
        StudySpec("ad-mpcc", (str(oval),), 2).check()
    with pytest.raises(TuneError, match="--storage 'nosuchdb://x'"):
        open_study(StudySpec("mpcc", (str(oval),), 2), "nosuchdb://x", "s")
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    open_study(StudySpec("mpcc", (str(oval),), 2), storage, "s")
    with pytest.raises(TuneError, match="made for other settings .*solver"):
        open_study(StudySpec("mpcc", (str(oval),), 2, solver="ipopt"), storage, "s")
    cli = subprocess.run([sys.executable, "-m", "admpcc.cli", "tune", "run", "--controller", "mpcc", "--scenarios",
                          "nosuch", "--trials", "1", "--out", str(tmp_path / "x")], capture_output=True, text=True)
    assert cli.returncode == 2 and "Traceback" not in cli.stderr
    assert cli.stderr.strip().splitlines()[-1].startswith("admpcc tune run: unknown scenario 'nosuch'")


def test_a_race_that_did_not_finish_pays_its_distance_at_a_crawl():
    done = {"outcome": "completed", "laps_requested": 2, "track_length_m": 900.0, "progress_m": 1800.0,
            "time_s": 120.0}
    assert race_cost(done) == 60.0
    crashed = {**done, "outcome": "crashed", "progress_m": 900.0, "time_s": 70.0}
    assert race_cost(crashed) == (70.0 + 900.0 / 2.0) / 2


@pytest.mark.slow
def test_the_result_file_round_trips_into_a_scenario(oval, tmp_path):
    from admpcc.tune.result import format_info, info, write_result
    from admpcc.tune.study import run_study

    spec = StudySpec("mpcc", (str(oval),), 2)
    out = tmp_path / "study"
    study = run_study(spec, out, progress=False)
    summary = write_result(study, spec, out, f"sqlite:///{out / 'study.db'}")
    assert info(out) == json.loads(json.dumps(summary)) and "Pareto front" in format_info(summary)
    best = study.best_params
    scenario = tmp_path / "tuned.toml"
    scenario.write_text(oval.read_text() .replace('track = "oval.csv"', f'track = "{oval.parent / "oval.csv"}"')
                        + f'[controller]\ntuned = "{out / "best.toml"}"\n')
    s = load_scenario(scenario)
    assert s.controller.mpcc.q == pytest.approx((best["q_c"], best["q_l"], best["q_v"]), rel=1e-12)
    assert s.controller.mpcc.profile_factor == pytest.approx(best["profile_factor"], rel=1e-12)
    assert s.controller.tuned == str((out / "best.toml").resolve())
    own = load_scenario(scenario).with_changes({"controller.mpcc.T_h": 15})
    assert own.controller.mpcc.T_h == 15 and own.controller.mpcc.q == s.controller.mpcc.q
    assert (out / "trials.png").read_bytes()[:4] == b"\x89PNG"
