"""A sweep's table: one row per race, every number read from the race's ``summary.json``."""

from __future__ import annotations

from ..outcome import failure_m, outcome
from ..report import cell as _cell
from ..report import write_csv

COLUMNS = ("track", "solver", "controller", "scenario", "scale", "laps", "completed_laps", "completed",
           "outcome", "failure_m", "lap_s", "vx", "offset_m", "max_offset_m", "compute_median_ms",
           "compute_p99_ms", "late_steps", "solver_failures", "steps", "failure_reason", "error")
"""Columns of ``sweep.csv``: lap time ``lap_s`` (mean over the completed laps, s), ``vx`` (mean,
m/s), ``offset_m`` / ``max_offset_m`` (mean and max |lateral offset|, m), compute time per control
step (median and 99th percentile, ms), ``late_steps`` (steps past the deadline), ``outcome`` (:data:`admpcc.outcome.OUTCOMES`), ``failure_m``
(progress at the crash or where the spin began, m) and ``failure_reason``, ``error`` (why a
race did not run)."""


def row(spec, summary: dict | None) -> dict:
    """The row of one race: ``spec`` (:class:`~admpcc.sweep.plan.SweepSpec`) and its summary, or
    ``{"error": why}`` / None for a race that did not run."""
    base = {"track": spec.track, "solver": spec.solver, "controller": spec.controller, "scenario": spec.scenario}
    if not summary or "error" in summary:
        return {**base, "error": (summary or {}).get("error", "not run")}
    s, ms = summary, summary["compute_ms"]
    return {**base, "scale": s["scale"], "laps": s["laps_requested"], "completed_laps": s["completed_laps"],
            "completed": outcome(s) == "completed", "outcome": outcome(s), "failure_m": failure_m(s),
            "lap_s": s["avg_lap_time_s"],
            "vx": s["avg_vx_mps"], "offset_m": s["avg_lateral_offset_m"], "max_offset_m": s["max_lateral_offset_m"],
            "compute_median_ms": ms["median"], "compute_p99_ms": ms["p99"], "late_steps": s.get("late_steps"),
            "solver_failures": s["solver_failures"],
            "steps": s["steps"], "failure_reason": s.get("failure_reason", s.get("crash_reason"))}


def table_rows(plan, results: dict) -> list[dict]:
    """One row per race of ``plan``, in its order."""
    return [row(spec, results.get(spec.key)) for spec in plan]


def write_table_csv(rows: list[dict], path):
    """``sweep.csv`` (:data:`COLUMNS`; empty cells for missing values)."""
    return write_csv(rows, COLUMNS, path)


def completion(rows: list[dict]) -> dict[str, tuple[int, int]]:
    """Per solver: ``(completed, races)``."""
    out: dict[str, tuple[int, int]] = {}
    for r in rows:
        done, n = out.get(r["solver"], (0, 0))
        out[r["solver"]] = (done + bool(r.get("completed")), n + 1)
    return out


def markdown(rows: list[dict], title: str) -> str:
    """``sweep.md``: the completion per solver, the table, each crash's explanation and the races
    that did not run."""
    done = ", ".join(f"{solver} {a}/{n}" for solver, (a, n) in completion(rows).items())
    lines = [f"# {title}", "", f"Completed: {done}.", "",
             ("| track | solver | laps | ended | lap [s] | mean vx [m/s] | mean / max offset [m] | "
              "compute median / p99 [ms] | failures |"), "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        if r.get("error"):
            lines.append(f"| {r['track']} | {r['solver']} | did not run | - | - | - | - | - | - |")
            continue
        crash = "-" if r["outcome"] == "completed" else \
            f"{r['outcome']} at {r['failure_m']:.0f} m" if r["failure_m"] is not None else r["outcome"]
        lines.append(f"| {r['track']} | {r['solver']} | {r['completed_laps']}/{r['laps']} | {crash} | "
                     f"{_cell(r['lap_s'])} | {_cell(r['vx'])} | {_cell(r['offset_m'])} / {_cell(r['max_offset_m'])} | "
                     f"{_cell(r['compute_median_ms'])} / {_cell(r['compute_p99_ms'])} | {r['solver_failures']} |")
    crashes = [r for r in rows if r.get("outcome") in ("crashed", "spun")]
    if crashes:
        lines += ["", "## Crashes and spins", ""]
        lines += [f"- **{r['track']}** ({r['solver']}): {r.get('failure_reason') or 'no explanation stored'}"
                  for r in crashes]
    failed = [r for r in rows if r.get("error")]
    if failed:
        lines += ["", "## Races that did not run", ""]
        lines += [f"- **{r['track']}** ({r['solver']}): {r['error']}" for r in failed]
    return "\n".join(lines) + "\n"
