"""The control step under load: several races at once on the machine's cores, each against its
deadline (:attr:`admpcc.controllers.ControllerSettings.deadline_ms`).

For each solver and each load level (races at a time), that many races of the paper's
single-surface lap (Oschersleben x 0.25, 1 lap, ``mpcc``) start together in their own processes,
once with the default deadline and once without one (a deadline too large to matter: the closed
loop of the code before deadlines). Per level: the steps' compute time over all its races (p99
and max), the steps over the default deadline, and with the deadline the late steps, the laps
completed and the lap times. Timings depend on what else the machine runs: compare levels of one
run only.

    run() -> {"deadline_ms", "cores", "levels": [{"solver", "races", "deadline", "p99_ms", ...}]}
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from ..race import run_race
from ..scenarios import load_scenario

LEVELS = (2, 4)
"""Races at a time."""
OFF_MS = 1e9
"""A deadline that never passes."""


def _race(solver: str, deadline_ms: float | None) -> dict:
    scenario = load_scenario("single-surface").with_changes(
        {"laps": 1, "controller.mpcc.solver": solver, "controller.deadline_ms": deadline_ms})
    summary, rec, *_ = run_race(scenario, "mpcc", progress=False)
    return {"compute_ms": [r["action"].timings_ms["total"] for r in rec.rows], "late": summary["late_steps"],
            "laps": summary["completed_laps"], "lap_s": summary["avg_lap_time_s"], "outcome": summary["outcome"],
            "deadline_ms": summary["deadline_ms"]}


def _level(solver: str, races: int, deadline_ms: float | None) -> dict:
    with ProcessPoolExecutor(max_workers=races) as pool:
        results = list(pool.map(_race, [solver] * races, [deadline_ms] * races))
    times = np.concatenate([r["compute_ms"] for r in results])
    default_ms = load_scenario("single-surface").controller.deadline_s * 1e3
    return {"solver": solver, "races": races, "deadline": "default" if deadline_ms is None else "off",
            "steps": int(times.size), "p99_ms": float(np.percentile(times, 99)), "max_ms": float(times.max()),
            "over_default_deadline": int(np.sum(times > default_ms)),
            "late_steps": int(sum(r["late"] for r in results)), "outcomes": [r["outcome"] for r in results],
            "lap_s": [r["lap_s"] for r in results]}


def run(levels=LEVELS, solvers=("fatrop", "ipopt")) -> dict:
    out = []
    for solver in solvers:
        for races in levels:
            for deadline_ms in (OFF_MS, None):
                out.append(_level(solver, races, deadline_ms))
    return {"deadline_ms": load_scenario("single-surface").controller.deadline_s * 1e3,
            "cores": os.cpu_count(), "levels": out}


def format_table(result: dict) -> str:
    lines = [f"Control step under load: single-surface lap races at once on {result['cores']} cores, default "
             f"deadline {result['deadline_ms']:.0f} ms",
             f"{'solver':<7} {'races':>5} {'deadline':>8} {'p99 ms':>7} {'max ms':>7} {'over':>5} {'late':>5} "
             f"{'steps':>6}  outcomes"]
    for r in result["levels"]:
        lines.append(f"{r['solver']:<7} {r['races']:>5} {r['deadline']:>8} {r['p99_ms']:>7.1f} {r['max_ms']:>7.1f} "
                     f"{r['over_default_deadline']:>5d} {r['late_steps']:>5d} {r['steps']:>6d}  "
                     + ", ".join(r["outcomes"]))
    lines.append("over: steps over the default deadline; late: steps whose plan was discarded at it")
    return "\n".join(lines)
