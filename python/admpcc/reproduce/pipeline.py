"""``admpcc reproduce``: the paper's tables and figures from our races, and a robustness table.

Writes into ``OUT``: ``runs/KEY/`` (each race), ``table1.csv``, ``table2.csv``,
``robustness.csv``, the figures (trajectories coloured by speed with the zones shaded, speed over
``theta``, estimated against true ``eta``, ``q`` over ``theta``, compute-time histograms; the
ninth lap where there are ten, as the paper shows) and ``report.md`` tying them together with an
analysis written from the numbers. Every number in the tables is read from the races'
``summary.json``.
"""

from __future__ import annotations

import time
from pathlib import Path

from .._sim import Track
from ..defaults import RACE_TIMEOUT_S, SOLVERS
from ..layouts import ZONE_COUNT, ZONE_GAP_M, ZONE_LENGTH_M, ZONE_MU
from ..plots import compute_png, eta_png, q_png, speed_png, trajectories_png
from ..provenance import code_version, machine, now
from ..report import lap_only, write_csv
from ..runlog import read_log
from ..runs import run_all
from ..scenarios import load_scenario
from ..tracks import resolve_track
from . import analysis, paper, tables
from .plan import build_plan

QUICK = {"laps": 1, "variants": 2}


def _lap_length(scenario: str) -> float:
    s = load_scenario(scenario)
    return Track.from_csv(resolve_track(s.track), scale=s.scale).length


def _figures(results: dict, table: str, solver: str, out: Path, lap: int | None) -> list[str]:
    runs = []
    for key, s in results.items():
        if s.get("spec", {}).get("table") == table and s.get("solver") == solver:
            log_path = out / "runs" / key / "run.mcap"
            if log_path.is_file():
                log = read_log(log_path)
                runs.append((tables.row_name(s), lap_only(log, lap) if lap and s["completed_laps"] >= lap else log))
    runs = [(label, log) for label, log in runs if log.n_steps]
    if not runs:
        return []
    where = f", lap {lap}" if lap else ""
    md = []
    for suffix, draw, caption in (("trajectories", trajectories_png, "Trajectories (colour: speed)"),
                                  ("speed", speed_png, "Longitudinal speed over the lap"),
                                  ("eta", eta_png, "Pacejka parameters used (solid) and true (dotted)"),
                                  ("q", q_png, "MPCC weights"), ("compute", compute_png, "Compute time per step")):
        name = {"I": "table1", "II": "table2"}[table]
        png = draw(runs, out / f"{name}-{solver}-{suffix}.png", title=f"{caption}: Table {table}, {solver}{where}")
        md.append(f"![{caption}]({png.name})")
    return md


def reproduce(out="runs/reproduce", laps: int = 10, solvers=SOLVERS, variants: int = 20, seed: int = 0,
              executor: str = "dask", workers: int | None = None, scheduler: str | None = None, slurm=None,
              single: str = "single-surface", multi: str = "multi-surface", controllers=paper.ROWS,
              model: str | None = None, progress: bool = True,
              timeout_per_lap_s: float | None = RACE_TIMEOUT_S, tuned: dict | None = None) -> Path:
    """Run the plan (:func:`admpcc.reproduce.plan.build_plan`) and write the report; returns the
    path of ``report.md``. ``tuned``: controller (``mpcc``, ``a-mpcc``) -> the ``best.toml`` of
    its ``admpcc tune`` study, raced as the row ``NAME-tuned`` beside the paper's four."""
    if laps < 1 or variants < 0 or seed < 0 or (timeout_per_lap_s is not None and timeout_per_lap_s < 0):
        raise ValueError(f"--laps must be >= 1, --variants, --seed and --race-timeout >= 0, got {laps}, {variants}, "
                         f"{seed} and {timeout_per_lap_s}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    started, when = time.perf_counter(), now()
    plan = build_plan(single, multi, laps, list(solvers), variants, seed, _lap_length(multi), controllers, model,
                      tuned)

    specs = [{**spec.to_dict(), "plots": spec.log} for spec in plan]
    results = run_all(specs, out, executor, workers, scheduler, slurm, progress, timeout_per_lap_s)
    failed = {k: r["error"] for k, r in results.items() if "error" in r}
    ok = {k: r for k, r in results.items() if "error" not in r}
    by_table = {t: [s for s in ok.values() if s["spec"]["table"] == t] for t in ("I", "II", "robust")}
    t1 = tables.table_rows(by_table["I"], paper.TABLE_I)
    t2 = tables.table_rows(by_table["II"], paper.TABLE_II)
    unfinished = [s for s in specs if s["key"] in failed and s["table"] == "robust"]
    rob = tables.robustness_rows(by_table["robust"], unfinished)
    write_csv(t1, tables.TABLE_COLUMNS, out / "table1.csv")
    write_csv(t2, tables.TABLE_COLUMNS, out / "table2.csv")
    write_csv(rob, tables.ROBUST_COLUMNS, out / "robustness.csv")
    wall = time.perf_counter() - started
    m = machine()
    md = ["# Reproducing AD-MPCC", "",
          f"Made by `admpcc reproduce` ({code_version()}) on {when}, {wall / 60:.1f} min on {m['cpu']} "
          f"({m['cores']} cores), executor {executor}. Solvers: {', '.join(solvers)}. The paper's plant is a "
          "29-state multi-body model and ours the dynamic bicycle of SPEC §1: compare the ratios and the "
          "outcomes, not the seconds. Each control step has its deadline (`[controller] deadline_ms`); a "
          "race with late steps (the tables' failures / late) depends on how fast this machine was then.", "",
          f"## Table I: single surface, {laps} lap(s) ({single})", "", tables.markdown_table(t1), "",
          *analysis.single_surface(t1, solvers), ""]
    for solver in solvers:
        md += _figures(ok, "I", solver, out, 9 if laps >= 10 else None) + [""]
    md += [f"## Table II: multi surface, {load_scenario(multi).laps} lap(s) ({multi})", "", tables.markdown_table(t2), "",
           *analysis.multi_surface(t2, solvers), ""]
    for solver in solvers:
        md += _figures(ok, "II", solver, out, None) + [""]
    md += [f"## Robustness: {variants} seeded zone layouts of {multi}, 1 lap", "",
           f"Each variant replaces the zones by {ZONE_COUNT[0]}-{ZONE_COUNT[1]} zones (uniform), "
           f"{ZONE_LENGTH_M[0]:.0f}-{ZONE_LENGTH_M[1]:.0f} m long, at least {ZONE_GAP_M:.0f} m apart, "
           f"peak friction uniform in [{ZONE_MU[0]}, {ZONE_MU[1]}], mu 1.2 elsewhere; seeds {seed}..{seed + variants - 1}.",
           "", tables.markdown_robustness(rob), "", *analysis.robustness(rob), ""]
    if tuned:
        md += ["## Against the tuned constants", "",
               "Rows `NAME-tuned` race the constant settings found by `admpcc tune` ("
               + ", ".join(f"`{c}`: {p}" for c, p in tuned.items()) + "), tuned on scenarios and layout seeds "
               "apart from these.", "", *analysis.against_tuned(t1, rob, solvers), ""]
    if "oracle" in controllers:
        md += ["## Against the oracle", "",
               "The row `oracle` is the MPCC told the true surface (each stage planned with the grip "
               "where it is), with the fixed weights of `mpcc`: the lap a controller with those weights could "
               "drive knowing the grip ahead.", "",
               *analysis.against_oracle(t2, rob, solvers), ""]
    if failed:
        md += ["## Races that did not run", "", *[f"- `{k}`: {why}" for k, why in sorted(failed.items())], ""]
    path = out / "report.md"
    path.write_text("\n".join(md))
    return path
