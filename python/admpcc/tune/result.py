"""What a study leaves behind: ``best.toml`` (the best parameters as a settings file that a
scenario names with ``[controller] tuned = "OUT/best.toml"``), ``study.json`` (its provenance:
the study's settings and races, the MPCC configuration tuned, the code, the machine, the trials
and how the best improved) and ``trials.png``; :func:`info` reads them back for
``admpcc tune info``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import optuna
from matplotlib.figure import Figure

from ..provenance import code_version, machine, now, write_json
from ..scenarios import load_scenario
from ..settings import toml_text, to_dict
from .study import SPACE, StudySpec, changes, completed

BEST, SUMMARY, PLOT = "best.toml", "study.json", "trials.png"


def write_result(study: optuna.Study, spec: StudySpec, out, storage: str) -> dict:
    """Write ``best.toml``, ``study.json`` and ``trials.png`` into ``out``; the summary."""
    out = Path(out)
    trials = completed(study)
    if not trials:
        raise ValueError(f"study {study.study_name}: no completed trial yet")
    best = study.best_trial
    q = [best.params["q_c"], best.params["q_l"], best.params["q_v"]]
    header = (f"# admpcc tune: the best of {len(trials)} trials of {spec.controller} on "
              f"{', '.join(spec.scenarios) or '-'}" + (f" and {spec.layouts} layouts" if spec.layouts else "")
              + f"; {best.value:.3f} s per lap (study.json has the provenance)\n")
    (out / BEST).write_text(header + toml_text({"controller": {"mpcc": {"q": q, "profile_factor":
                                                                        best.params["profile_factor"]}}}))
    values = [t.value for t in sorted(trials, key=lambda t: t.number)]
    base = load_scenario(spec.scenarios[0] if spec.scenarios else spec.layout_scenario)
    summary = {"kind": "admpcc tune", "spec": json.loads(json.dumps(spec.__dict__)), "storage": storage,
               "study": study.study_name, "space": {k: list(v) for k, v in SPACE.items()},
               "best": {"params": best.params, "cost_s_per_lap": best.value, "trial": best.number,
                        "races": best.user_attrs.get("races")},
               "trials": len(trials), "failed": len(study.get_trials(states=(optuna.trial.TrialState.FAIL,))),
               "best_so_far": [float(v) for v in np.minimum.accumulate(values)],
               "pareto": pareto(trials),
               "mpcc": to_dict(base.with_changes(changes(best.params)).controller.mpcc),
               "races": spec.races(), "code_version": code_version(), "machine": machine(), "written": now(),
               "trial_seconds": round(sum((t.datetime_complete - t.datetime_start).total_seconds() for t in trials), 1),
               "elapsed_s": round((max(t.datetime_complete for t in trials)
                                   - min(t.datetime_start for t in trials)).total_seconds(), 1)}
    write_json(out / SUMMARY, summary)
    _plot(values, out / PLOT, f"admpcc tune {spec.controller}: {len(trials)} trials")
    return summary


def pareto(trials) -> list[dict]:
    """The trials no other beats in both the share of races completed and the mean lap time of
    those completed (the study's one cost weighs the two; this shows the trade-off it chose on)."""
    points = []
    for t in trials:
        races = t.user_attrs.get("races") or {}
        laps = [r["lap_s"] for r in races.values() if r["outcome"] == "completed" and r.get("lap_s") is not None]
        points.append({"trial": t.number, "completed": len(laps) / max(len(races), 1),
                       "lap_s": float(np.mean(laps)) if laps else None, "params": t.params})
    def beaten(a, b):  # b at least as good in both, better in one
        la, lb = a["lap_s"] or np.inf, b["lap_s"] or np.inf
        return b["completed"] >= a["completed"] and lb <= la and (b["completed"] > a["completed"] or lb < la)
    front = [a for a in points if not any(beaten(a, b) for b in points)]
    return sorted(front, key=lambda a: (-a["completed"], a["lap_s"] or np.inf))


def _plot(values: list[float], path: Path, title: str) -> Path:
    fig = Figure(figsize=(7.0, 3.6), constrained_layout=True)
    ax = fig.add_subplot()
    ax.plot(np.arange(len(values)), values, ".", color="0.5", label="trial")
    ax.plot(np.arange(len(values)), np.minimum.accumulate(values), "-", color="C0", label="best so far")
    ax.set(xlabel="trial", ylabel="cost, s per lap", title=title, ylim=(min(values) * 0.98, np.percentile(values, 90) * 1.05))
    ax.legend()
    fig.savefig(path, dpi=110)
    return path


def info(out) -> dict:
    """The study summary that :func:`write_result` wrote into ``out``."""
    path = Path(out) / SUMMARY
    if not path.is_file():
        raise ValueError(f"{out}: no study here (no {SUMMARY}; run `admpcc tune run --out {out}`)")
    return json.loads(path.read_text())


def format_info(summary: dict) -> str:
    b, s = summary["best"], summary["spec"]
    p = b["params"]
    trend = summary["best_so_far"]
    marks = [trend[min(len(trend) - 1, k)] for k in (9, 24, 49, 99) if k < len(trend)]
    lines = [f"study {summary['study']} ({summary['storage']}): {summary['trials']} trials, {summary['failed']} failed, "
             f"{summary['elapsed_s']:.0f} s from the first trial's start to the last's end "
             f"({summary['trial_seconds']:.0f} s in trials)",
             f"controller {s['controller']} ({s['solver']}) on {', '.join(s['scenarios']) or '-'}"
             + (f" and {s['layouts']} layouts from seed {s['layout_seed']}" if s["layouts"] else ""),
             f"best (trial {b['trial']}): q = ({p['q_c']:.4g}, {p['q_l']:.4g}, {p['q_v']:.4g}), "
             f"profile_factor {p['profile_factor']:.3f}: {b['cost_s_per_lap']:.3f} s per lap",
             "best so far after 10 / 25 / 50 / 100 trials: " + (" / ".join(f"{v:.3f}" for v in marks) or "-")]
    lines += [f"  {name}: {r['outcome']}, {r['cost']:.2f} s per lap" for name, r in (b["races"] or {}).items()]
    lines.append("Pareto front (share of races completed, mean lap of those):")
    for f in summary["pareto"]:
        q = f["params"]
        lap = "-" if f["lap_s"] is None else f"{f['lap_s']:.2f} s"
        lines.append(f"  trial {f['trial']}: {100 * f['completed']:.0f} %, {lap}; q = ({q['q_c']:.4g}, {q['q_l']:.4g}, "
                     f"{q['q_v']:.4g}), profile_factor {q['profile_factor']:.3f}")
    return "\n".join(lines)
