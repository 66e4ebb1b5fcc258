"""The reproduction's tables, as rows (CSV) and Markdown, computed from the races' summaries."""

from __future__ import annotations

import numpy as np

from ..outcome import failure_m, outcome
from ..report import cell
from . import paper

TABLE_COLUMNS = ("controller", "solver", "completed_laps", "laps", "outcome", "failure_m", "lap_s", "vx", "offset_m",
                 "max_offset_m", "compute_mean_ms", "compute_median_ms", "compute_p99_ms", "solver_failures",
                 "late_steps", "steps", "lap_ratio", "offset_ratio", "paper_lap_s", "paper_offset_m", "paper_lap_ratio",
                 "paper_offset_ratio")
ROBUST_COLUMNS = ("controller", "solver", "variants", "completed", "completion_rate", "mean_lap_s_completed",
                  "failed_m", "unfinished")


def row_name(summary: dict) -> str:
    """The row of a race: its controller, or the name its spec gives (``mpcc-tuned``)."""
    return summary.get("spec", {}).get("name") or summary["controller"]


def _row(summary: dict, paper_table: dict) -> dict:
    c, ms = row_name(summary), summary["compute_ms"]
    ref = paper_table.get(c) or {}
    return {"controller": c, "solver": summary["solver"], "completed_laps": summary["completed_laps"],
            "laps": summary["laps_requested"], "outcome": outcome(summary), "failure_m": failure_m(summary),
            "lap_s": summary["avg_lap_time_s"], "vx": summary["avg_vx_mps"], "offset_m": summary["avg_lateral_offset_m"],
            "max_offset_m": summary["max_lateral_offset_m"], "compute_mean_ms": ms["mean"],
            "compute_median_ms": ms["median"], "compute_p99_ms": ms["p99"],
            "solver_failures": summary["solver_failures"], "late_steps": summary.get("late_steps"),
            "steps": summary["steps"],
            "paper_lap_s": ref.get("lap_s"), "paper_offset_m": ref.get("offset_m"),
            "paper_lap_ratio": paper.ratio(paper_table, c, "lap_s"),
            "paper_offset_ratio": paper.ratio(paper_table, c, "offset_m")}


def table_rows(summaries: list[dict], paper_table: dict) -> list[dict]:
    """One row per race, with its lap time and offset over the same solver's MPCC (finished
    races only) beside the paper's."""
    rows = [_row(s, paper_table) for s in summaries]
    base = {r["solver"]: r for r in rows if r["controller"] == "mpcc" and r["outcome"] == "completed"}
    for r in rows:
        b = base.get(r["solver"])
        done = r["outcome"] == "completed"
        for key, ref in (("lap_ratio", "lap_s"), ("offset_ratio", "offset_m")):
            r[key] = r[ref] / b[ref] if b and done and r[ref] is not None and b[ref] else None
    order = {c: i for i, c in enumerate(paper.ORDER)}
    return sorted(rows, key=lambda r: (r["solver"], order.get(r["controller"], 99)))


def robustness_rows(summaries: list[dict], unfinished: list[dict] = ()) -> list[dict]:
    """Per controller and solver: variants raced, completion rate, mean lap time of the
    completed, where the others crashed or spun (``variant:metres``, a spin marked ``s``: ``2:262s``)
    and the variants whose race did not
    finish (``unfinished``: the specs of races stopped at their time limit or that raised; they
    count as not completed)."""
    groups: dict = {}
    for s in summaries:
        groups.setdefault((row_name(s), s["solver"]), []).append(s)
    stopped: dict = {}
    for spec in unfinished:
        name = spec.get("name") or spec["controller"]
        groups.setdefault((name, spec["solver"]), [])
        stopped.setdefault((name, spec["solver"]), []).append(spec["variant"])
    order = {c: i for i, c in enumerate(paper.ORDER)}
    rows = []
    for (c, solver), group in sorted(groups.items(), key=lambda kv: (kv[0][1], order.get(kv[0][0], 99))):
        done = [s for s in group if outcome(s) == "completed"]
        failed = sorted((s["spec"]["variant"], failure_m(s), "s" if outcome(s) == "spun" else "") for s in group
                        if outcome(s) in ("crashed", "spun"))
        missing = sorted(stopped.get((c, solver), []))
        raced = len(group) + len(missing)
        rows.append({"controller": c, "solver": solver, "variants": raced, "completed": len(done),
                     "completion_rate": len(done) / raced,
                     "mean_lap_s_completed": float(np.mean([s["avg_lap_time_s"] for s in done])) if done else None,
                     "failed_m": " ".join(f"{v}:{m:.0f}{mark}" for v, m, mark in failed),
                     "unfinished": " ".join(str(v) for v in missing)})
    return rows


def markdown_table(rows: list[dict]) -> str:
    """Table I or II as Markdown: our numbers, then the paper's and the ratios beside them."""
    head = ("| controller | solver | laps | ended | lap [s] | mean vx [m/s] | mean / max offset [m] | "
            "compute mean / median / p99 [ms] | failures / late | lap / MPCC (paper) | offset / MPCC (paper) | paper lap [s] |")
    lines = [head, "|---|---|" + "---:|" * 10]
    for r in rows:
        crash = f"{r['outcome']} at {r['failure_m']:.0f} m" if r["outcome"] in ("crashed", "spun") else \
            "-" if r["outcome"] == "completed" else r["outcome"]
        paper_lap = "crashed" if r["paper_lap_s"] is None and r["paper_offset_m"] is None else cell(r["paper_lap_s"])
        lines.append(
            f"| {r['controller']} | {r['solver']} | {r['completed_laps']}/{r['laps']} | {crash} | {cell(r['lap_s'])} | "
            f"{cell(r['vx'], 3)} | {cell(r['offset_m'], 3)} / {cell(r['max_offset_m'], 2)} | "
            f"{cell(r['compute_mean_ms'])} / {cell(r['compute_median_ms'])} / {cell(r['compute_p99_ms'])} | "
            f"{r['solver_failures']} / {cell(r['late_steps'])} | {cell(r['lap_ratio'], 3)} ({cell(r['paper_lap_ratio'], 3)}) | "
            f"{cell(r['offset_ratio'], 3)} ({cell(r['paper_offset_ratio'], 3)}) | {paper_lap} |")
    return "\n".join(lines)


def markdown_robustness(rows: list[dict]) -> str:
    lines = ["| controller | solver | completed | rate | mean lap of the completed [s] | crashed or spun (s) "
             "(variant:m) "
             "| unfinished (variant) |", "|---|---|---:|---:|---:|---|---|"]
    for r in rows:
        lines.append(f"| {r['controller']} | {r['solver']} | {r['completed']}/{r['variants']} | "
                     f"{100 * r['completion_rate']:.0f} % | {cell(r['mean_lap_s_completed'])} | {r['failed_m'] or '-'} "
                     f"| {r['unfinished'] or '-'} |")
    return "\n".join(lines)
