"""``admpcc report``: finished races side by side, as the paper presents them.

Each run folder holds ``summary.json`` and ``run.mcap`` (what ``admpcc race`` writes). Runs are
grouped by scenario; each group gets a table in the layout of the paper's Tables I and II (a row
per metric, a column per controller, how a run ended where it did not finish (*crashed*, *spun*,
*unfinished*), the best finisher in
bold) and overlays in the layout of Figs. 3-8: trajectories, speed profiles and the Pacejka
parameters. The paper shows its ninth lap of ten; ``lap`` selects one lap the same way.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .outcome import ending, outcome
from .plots import eta_png, speed_png, trajectories_png
from .runlog import RaceLog, read_log


class ReportError(ValueError):
    """A run folder that cannot be reported on; the message names it."""


@dataclass
class Run:
    """One race: its column label, folder, ``summary.json`` and decoded log (None if absent)."""

    label: str
    folder: Path
    summary: dict
    log: RaceLog | None


def load_runs(folders) -> list[Run]:
    """The runs of ``folders``; a label is the controller, with the folder when two would clash."""
    runs = []
    for folder in map(Path, folders):
        try:
            summary = json.loads((folder / "summary.json").read_text())
        except FileNotFoundError:
            raise ReportError(f"{folder}: no summary.json (not a finished `admpcc race --out` folder)") from None
        except json.JSONDecodeError as e:
            raise ReportError(f"{folder}/summary.json: not valid JSON: {e}") from None
        log = read_log(folder / "run.mcap") if (folder / "run.mcap").exists() else None
        runs.append(Run(summary.get("controller", folder.name), folder, summary, log))
    labels = [r.label for r in runs]
    for r in runs:
        if labels.count(r.label) > 1:
            r.label = f"{r.label} ({r.folder.name})"
    return runs


def _fmt(v, digits: int) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def write_csv(rows: list[dict], columns, path) -> Path:
    """``rows`` as a CSV file of ``columns`` (an empty cell for a missing or None value)."""
    path = Path(path)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(columns))
        w.writeheader()
        for r in rows:
            w.writerow({k: "" if r.get(k) is None else r[k] for k in columns})
    return path


def cell(v, digits: int = 2) -> str:
    """A table cell: ``-`` for missing, yes/no, floats to ``digits`` places."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return f"{v:.{digits}f}" if isinstance(v, float) else str(v)


#: Table rows: (heading, value of a summary, digits, which is best: min, max or None).
METRICS = (
    ("Avg. lap time [s]", lambda s: s["avg_lap_time_s"], 2, min),
    ("Avg. $v_x$ [m/s]", lambda s: s["avg_vx_mps"], 3, max),
    ("Avg. lateral offset [m]", lambda s: s["avg_lateral_offset_m"], 3, min),
    ("Avg. comp. time [ms]", lambda s: s["compute_ms"]["mean"], 2, min),
    ("p99 comp. time [ms]", lambda s: s["compute_ms"]["p99"], 2, min),
)


def results_table(runs: list[Run]) -> str:
    """The markdown table of one scenario's runs (rows: metrics, columns: runs)."""
    finished = [outcome(r.summary) == "completed" for r in runs]
    lines = ["| | " + " | ".join(r.label for r in runs) + " |", "|---|" + "---:|" * len(runs)]
    for heading, value, digits, best in METRICS:
        values = [value(r.summary) for r in runs]
        ok = [v for v, f in zip(values, finished) if f and v is not None]
        top = best(ok) if ok else None
        cells = []
        for v, f, r in zip(values, finished, runs):
            cell = f"*{outcome(r.summary)}*" if not f else _fmt(v, digits)
            cells.append(f"**{cell}**" if f and v is not None and v == top and len(ok) > 1 else cell)
        lines.append(f"| {heading} | " + " | ".join(cells) + " |")
    laps = [f"{r.summary['completed_laps']}/{r.summary['laps_requested']}" for r in runs]
    ended = [ending(r.summary) for r in runs]
    failures = [f"{r.summary['solver_failures']} / {r.summary['steps']}" for r in runs]
    for heading, cells in (("Completed laps", laps), ("Ended", ended), ("Solver failures / steps", failures)):
        lines.append(f"| {heading} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def lap_only(log: RaceLog, lap: int) -> RaceLog:
    """The steps of lap ``lap`` (1-based) only."""
    keep = log.steps["progress.lap"] == lap - 1 if log.n_steps else np.zeros(0, dtype=bool)
    return dataclasses.replace(log, steps={k: v[keep] for k, v in log.steps.items()})


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-") or "runs"


def write_report(folders, out, lap: int | None = None) -> Path:
    """Writes ``out/report.md`` and its figures; returns the markdown's path."""

    runs = load_runs(folders)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    groups: dict[str, list[Run]] = {}
    for r in runs:
        groups.setdefault(r.summary["scenario"], []).append(r)
    where = f", lap {lap}" if lap else ""
    md = ["# Race report", "", "Runs: " + ", ".join(f"`{r.folder}` ({r.label})" for r in runs), ""]
    for number, (scenario, group) in enumerate(groups.items(), start=1):
        s = group[0].summary
        md += [f"## Table {number}: {scenario} ({s['track']} x{s['scale']:g}, {s['laps_requested']} lap(s))",
               "", results_table(group), ""]
        logs = [(r.label, lap_only(r.log, lap) if lap else r.log) for r in group if r.log is not None]
        missing = [r.label for r in group if r.log is None]
        if missing:
            md += [f"No run.mcap for {', '.join(missing)}: left out of the figures.", ""]
        empty = [label for label, log in logs if not log.n_steps]
        if empty:
            md += [f"No steps{where} in {', '.join(empty)}.", ""]
        logs = [(label, log) for label, log in logs if log.n_steps]
        if not logs:
            continue
        slug = _slug(scenario)
        figures = (("trajectories", trajectories_png, "Trajectories"), ("speed", speed_png, "Longitudinal speed"),
                   ("eta", eta_png, "Pacejka parameters, used (solid) and true (dotted)"))
        for suffix, draw, caption in figures:
            png = draw(logs, out / f"{slug}-{suffix}.png", title=f"{caption}: {scenario}{where}")
            md += [f"![{caption}: {scenario}{where}]({png.name})", ""]
    path = out / "report.md"
    path.write_text("\n".join(md))
    return path
