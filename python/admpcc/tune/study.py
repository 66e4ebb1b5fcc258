"""``admpcc tune``: the best constant parameters of a controller, by Bayesian optimisation.

The parameters (:data:`SPACE`) are the MPCC's weights ``q = (q_c, q_l, q_v)``, each in log space
within the box ``Q`` of :mod:`admpcc.defaults`, and the viability envelope's share of the
believed grip (``MPCCConfig.profile_factor``), which above ``q_v`` of about 1000 sets the lap
more than ``q`` does. A trial races every scenario of the study with them (each race in its own
process under the time limit ``admpcc reproduce`` uses, on any executor of
:mod:`admpcc.executors`) and scores their mean cost (:func:`race_cost`): the race's time per lap,
where a race that did not finish pays as if it had crawled the rest at :data:`CRAWL_MPS`. One
number rewards speed and punishes a crash in proportion to how much of the race it lost, so a
constant that crashes one layout in ten is worse than a slightly slower one that finishes all.

Optuna's TPE sampler (seeded) proposes the parameters; the study lives in an Optuna storage
(``sqlite:///OUT/study.db`` by default, any database URL Optuna takes), so that a run that is
killed resumes where it stopped and several ``admpcc tune run`` processes share one study (give
each its own ``--seed``, or their samplers propose the same first trials). A
trial whose process died (no heartbeat for :data:`GRACE_S`) is failed and tried once more by the
next trial that starts, and the study stops once it holds ``trials`` completed trials. A race's
folder is named by its parameters, so a retried trial reuses the races that had finished.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import optuna

from .._sim import Track
from ..defaults import Q_HIGH, Q_LOW, RACE_TIMEOUT_S
from ..executors import ExecutorError, make_executor
from ..layouts import zone_layout
from ..runs import run_all
from ..scenarios import load_scenario
from ..tracks import resolve_track

SPACE = {"q_c": (Q_LOW[0], Q_HIGH[0], True), "q_l": (Q_LOW[1], Q_HIGH[1], True),
         "q_v": (Q_LOW[2], Q_HIGH[2], True), "profile_factor": (0.6, 1.0, False)}
"""Each parameter's ``(low, high, log)``: the weights in log space within ``Q``, the envelope's
share of the grip in [0.6, 1] (below, the car crawls through every corner)."""
CRAWL_MPS = 2.0
"""The speed, m/s, at which a race that did not finish is charged for the distance it left."""
HEARTBEAT_S, GRACE_S = 20, 60
"""A trial records that it is alive every ``HEARTBEAT_S`` s; one silent for ``GRACE_S`` s died."""
LAYOUT_SEED = 1000
"""First seed of a study's zone layouts: ``admpcc reproduce`` uses 0 .. 19, so the layouts a
constant is tuned on are never those it is reported on."""


class TuneError(ValueError):
    """A study that cannot run as asked; the message says why."""


@dataclass(frozen=True)
class StudySpec:
    """What a study tunes, and on what: the ``controller`` (``mpcc`` or ``a-mpcc``), its MPCC's
    ``solver``, the ``scenarios`` (built-in names or TOML paths, each raced as it is), ``layouts``
    seeded zone layouts of ``layout_scenario`` from ``layout_seed`` on, the ``seed`` of the
    sampler and the ``trials`` to complete."""

    controller: str
    scenarios: tuple[str, ...]
    trials: int
    solver: str = "fatrop"
    layouts: int = 0
    layout_scenario: str = "multi-surface"
    layout_seed: int = LAYOUT_SEED
    seed: int = 0

    def races(self) -> list[dict]:
        """The races of one trial, as :mod:`admpcc.runs` specs without their key and changes."""
        out = [{"name": Path(s).stem if s.endswith(".toml") else s, "scenario": s} for s in self.scenarios]
        if self.layouts:
            base = load_scenario(self.layout_scenario)
            length = Track.from_csv(str(resolve_track(base.track)), scale=base.scale).length
            for k in range(self.layouts):
                zones = zone_layout(length, np.random.default_rng(self.layout_seed + k))
                out.append({"name": f"{base.name}-layout{self.layout_seed + k}", "scenario": self.layout_scenario,
                            "zones": [list(z) for z in zones]})
        return out

    def check(self) -> None:
        """:class:`TuneError` for anything that would fail in the first trial."""
        if self.controller not in ("mpcc", "a-mpcc"):
            raise TuneError(f"--controller: tunes the constant-weight controllers mpcc and a-mpcc, got {self.controller!r}")
        if not self.scenarios and not self.layouts:
            raise TuneError("--scenarios: name at least one scenario (or ask for --layouts)")
        try:
            for s in (*self.scenarios, *((self.layout_scenario,) if self.layouts else ())):
                resolve_track(load_scenario(s).track)
            self.races()
        except (LookupError, ValueError, OSError) as e:
            raise TuneError(str(e)) from None


def race_cost(summary: dict) -> float:
    """A race's time per requested lap, s; one that did not finish is charged the rest of its
    distance at :data:`CRAWL_MPS` (module docstring)."""
    laps = summary["laps_requested"]
    left = max(0.0, laps * summary["track_length_m"] - summary["progress_m"]) if summary["outcome"] != "completed" else 0.0
    return (summary["time_s"] + left / CRAWL_MPS) / laps


def _params_key(params: dict) -> str:
    text = json.dumps({k: round(v, 12) for k, v in sorted(params.items())})
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def changes(params: dict) -> dict:
    """The scenario changes that set a trial's parameters."""
    return {"controller.mpcc.q": [params["q_c"], params["q_l"], params["q_v"]],
            "controller.mpcc.profile_factor": params["profile_factor"]}


def evaluate(spec: StudySpec, params: dict, out: Path, runner, timeout_per_lap_s: float | None = RACE_TIMEOUT_S) -> dict:
    """Race ``params`` on every race of ``spec`` on the executor ``runner``: ``{"cost", "races":
    {name: cost and outcome}}``. A race that raised or was stopped at its time limit costs its
    whole distance at the crawl."""
    folder = out / "races" / _params_key(params)
    races = spec.races()
    specs = [{**r, "key": r["name"], "controller": spec.controller, "solver": spec.solver, "log": False,
              "changes": changes(params)} for r in races]
    results = run_all(specs, folder, progress=False, timeout_per_lap_s=timeout_per_lap_s, runner=runner)
    costs = {}
    for race in specs:
        s = results[race["key"]]
        if "error" in s:
            scenario = load_scenario(race["scenario"])
            length = Track.from_csv(str(resolve_track(scenario.track)), scale=scenario.scale).length
            costs[race["key"]] = {"cost": length / CRAWL_MPS, "outcome": "error", "error": s["error"][:200]}
        else:
            costs[race["key"]] = {"cost": race_cost(s), "outcome": s["outcome"], "lap_s": s["avg_lap_time_s"]}
    return {"cost": float(np.mean([c["cost"] for c in costs.values()])), "races": costs}


def open_study(spec: StudySpec, storage: str, name: str, heartbeat_s: int = HEARTBEAT_S,
               grace_s: int = GRACE_S) -> optuna.Study:
    """The study in ``storage`` (created, or loaded to continue); refuses one made for another spec."""
    try:
        with warnings.catch_warnings():  # the heartbeat's retry is "experimental" since Optuna 2.8
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            retry = optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=1)
            rdb = optuna.storages.RDBStorage(storage, heartbeat_interval=heartbeat_s, grace_period=grace_s,
                                             heartbeat_stale_trial_callback=retry)
    except (ValueError, ImportError, optuna.exceptions.OptunaError) as e:
        raise TuneError(f"--storage {storage!r}: {e}") from None
    except Exception as e:  # SQLAlchemy's own errors for a URL it cannot open
        raise TuneError(f"--storage {storage!r}: {type(e).__name__}: {str(e).splitlines()[0]}") from None
    sampler = optuna.samplers.TPESampler(seed=spec.seed, multivariate=True)
    study = optuna.create_study(storage=rdb, study_name=name, direction="minimize", sampler=sampler,
                                load_if_exists=True)
    # What the trials race must agree; the trials to reach and the sampler's seed may differ (a
    # study continued to more trials, several processes each with its own seed).
    free = ("trials", "seed")
    recorded = study.user_attrs.get("spec")
    recorded = None if recorded is None else {k: v for k, v in recorded.items() if k not in free}
    mine = {k: v for k, v in json.loads(json.dumps(spec.__dict__)).items() if k not in free}
    if recorded is None:
        study.set_user_attr("spec", mine)
    elif recorded != mine:
        diff = sorted(k for k in mine if recorded.get(k) != mine[k])
        raise TuneError(f"study {name!r} in {storage} was made for other settings ({', '.join(diff)} differ): "
                        "use another --out or --storage")
    return study


def completed(study: optuna.Study) -> list:
    return study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))


def run_study(spec: StudySpec, out, storage: str | None = None, executor: str = "serial", workers: int | None = None,
              scheduler: str | None = None, slurm=None, timeout_per_lap_s: float | None = RACE_TIMEOUT_S,
              progress: bool = True, heartbeat_s: int = HEARTBEAT_S, grace_s: int = GRACE_S) -> optuna.Study:
    """Run (or continue) the study of ``spec`` in ``out`` until it holds ``spec.trials`` completed
    trials (module docstring); the study. ``heartbeat_s`` and ``grace_s``: how often a running
    trial says it is alive, and after how long a silent one is taken for dead and retried."""
    spec.check()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    storage = storage or f"sqlite:///{(out / 'study.db').resolve()}"
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = open_study(spec, storage, f"admpcc-{spec.controller}", heartbeat_s, grace_s)
    started = time.perf_counter()

    def objective(trial: optuna.Trial) -> float:
        params = {k: trial.suggest_float(k, lo, hi, log=log) for k, (lo, hi, log) in SPACE.items()}
        result = evaluate(spec, params, out, runner, timeout_per_lap_s)
        trial.set_user_attr("races", result["races"])
        return result["cost"]

    def stop_when_done(study: optuna.Study, _trial) -> None:
        if len(completed(study)) >= spec.trials:
            study.stop()
        if progress:
            best = study.best_value if completed(study) else math.nan
            print(f"tune {spec.controller}: {len(completed(study))}/{spec.trials} trials, best {best:.3f} s per lap, "
                  f"{time.perf_counter() - started:.0f} s", flush=True)

    if len(completed(study)) < spec.trials:
        try:
            runner = make_executor(executor, workers, scheduler, slurm)
        except ExecutorError as e:
            raise TuneError(str(e)) from None
        try:
            study.optimize(objective, n_trials=None, callbacks=[stop_when_done], catch=())
        finally:
            runner.close()
    return study
