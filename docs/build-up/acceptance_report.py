"""Issue 38's acceptance tables and plot from the races of `acceptance.sh`.

Reads runs/build-up-acceptance/NAME/runs/TRACK-SOLVER/summary.json (NAME: controller, caution,
zones seed, solver; git-ignored) and writes docs/build-up/acceptance/README.md (the tables),
laps.json (each race's outcome and lap times, the tables' data) and approach.png (each lap
against the oracle's on the same layout). A layout is a circuit with its seeded zones.
Usage: python docs/build-up/acceptance_report.py COMMIT [SOLVER [ORACLE_SOLVER]]
(ORACLE_SOLVER: take the oracle's laps from that solver's run, where SOLVER's has none.)
"""

import json
import re
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

RUNS, OUT = Path("runs/build-up-acceptance"), Path("docs/build-up/acceptance")
CONFIGS = ("a-mpcc-none", "a-mpcc-build-up", "a-mpcc-build-up-1s", "ad-mpcc-none", "ad-mpcc-build-up")
LAPS = 10


def races(solver: str) -> dict:
    """``{config: {layout: race}}``, a race as its outcome, lap times, failures and late steps."""
    out = {}
    for f in sorted(RUNS.glob(f"*-seed*-{solver}/runs/*/summary.json")):
        name = re.fullmatch(rf"(.+)-seed(\d+)-{solver}", f.parts[-4])
        s = json.loads(f.read_text())
        out.setdefault(name[1].replace("oracle-none", "oracle"), {})[f"{s['track']} seed {name[2]}"] = {
            "outcome": s["outcome"], "laps": s["completed_laps"], "failure_m": s["failure_m"],
            "lap_times_s": s["lap_times_s"], "failed_solves": s["solver_failures"], "late_steps": s["late_steps"],
            "zones": [[z["start_m"], z["end_m"], z["mu_true"]] for z in s["surface_zones"]]}
    return out


def ratios(config: dict, oracle: dict, lap: int) -> list[float]:
    """Lap ``lap``'s time over the oracle's, on each layout where both drove it."""
    return [r["lap_times_s"][lap - 1] / oracle[k]["lap_times_s"][lap - 1] for k, r in config.items()
            if k in oracle and len(r["lap_times_s"]) >= lap and len(oracle[k]["lap_times_s"]) >= lap]


def spread(values: list[float]) -> str:
    return f"{np.median(values):.3f} / {max(values):.3f}" if values else "-"


def tables(data: dict, commit: str, solver: str, oracle_solver: str) -> str:
    oracle = data.get("oracle", {})
    configs = [c for c in CONFIGS if c in data]
    layouts = sorted({k for c in data.values() for k in c})
    lines = [f"# Issue 38's acceptance run: {solver}, at {commit}", "",
             f"Made by `docs/build-up/acceptance.sh {solver}` and `docs/build-up/acceptance_report.py`: "
             f"{len(layouts)} layouts (circuits x 0.25 with `--zones-seed` 200 and 300), {LAPS} laps, "
             "the scenarios of `docs/build-up/scenarios/multi-10-*.toml`, two races at a time on the "
             "2-vCPU development machine. The oracle knows the true surface (same `q` as `a-mpcc`)"
             + (f"; its laps are {oracle_solver}'s." if oracle_solver != solver else "."), "",
             "## Every layout, every lap", "",
             "| controller, caution | layouts completing 10 laps | crashes or spins on lap 1, 2, ..., 10 "
             "| failed solves / late steps (all races) |", "|---|---:|---|---:|"]
    for c in configs + ["oracle"] * ("oracle" in data):
        rs = data[c].values()
        per_lap = [sum(1 for r in rs if r["outcome"] != "completed" and r["laps"] == k) for k in range(LAPS)]
        lines.append(f"| {c} | {sum(r['outcome'] == 'completed' for r in rs)} / {len(rs)} | "
                     f"{', '.join(map(str, per_lap))} | {sum(r['failed_solves'] for r in rs)} / "
                     f"{sum(r['late_steps'] for r in rs)} |")
    lines += ["", "## Lap by lap against the oracle (lap time / the oracle's on the same layout: median / "
              "worst over the layouts that drove the lap; the count of them)", "",
              "| lap | " + " | ".join(configs) + " |", "|---:|" + "---|" * len(configs)]
    for lap in range(1, LAPS + 1):
        cells = []
        for c in configs:
            r = ratios(data[c], oracle, lap)
            cells.append(f"{spread(r)} ({len(r)})")
        lines.append(f"| {lap} | " + " | ".join(cells) + " |")
    lines += ["", "## Crashes and spins", ""]
    for c in configs:
        for k, r in sorted(data[c].items()):
            if r["outcome"] != "completed":
                lines.append(f"- {c}, {k}: {r['outcome']} at {r['failure_m']:.0f} m, lap {r['laps'] + 1}")
    lines += ["", "![each lap against the oracle](approach.png)", ""]
    return "\n".join(lines)


def plot(data: dict, path: Path) -> None:
    oracle = data.get("oracle", {})
    fig, ax = plt.subplots(figsize=(7, 4))
    for c in (c for c in CONFIGS if c in data):
        laps = [k for k in range(1, LAPS + 1) if ratios(data[c], oracle, k)]
        line, = ax.plot(laps, [np.median(ratios(data[c], oracle, k)) for k in laps], marker="o", label=f"{c}, median")
        ax.plot(laps, [max(ratios(data[c], oracle, k)) for k in laps], ls="--", color=line.get_color(),
                label=f"{c}, worst")
    ax.axhline(1.05, color="grey", lw=0.8, ls=":", label="5 % over the oracle")
    ax.set(xlabel="lap", ylabel="lap time / oracle's", title="Each lap against the oracle on the same layout")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    commit, solver = sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else "fatrop"
    oracle_solver = sys.argv[3] if len(sys.argv) > 3 else solver
    data = races(solver)
    if "oracle" not in data and oracle_solver != solver:
        data["oracle"] = races(oracle_solver).get("oracle", {})
    out = OUT / solver
    out.mkdir(parents=True, exist_ok=True)
    (out / "laps.json").write_text(json.dumps({"commit": commit, "solver": solver, "races": data}, indent=1) + "\n")
    (out / "README.md").write_text(tables(data, commit, solver, oracle_solver))
    plot(data, out / "approach.png")
    print(f"wrote {out}/README.md, laps.json and approach.png")


if __name__ == "__main__":
    main()
