"""The states to label (SPEC §7): closed-loop MPCC laps with the true ``eta(mu)`` on one surface.

For each friction ``mu`` the scenario is driven with ``mu`` everywhere by the MPCC that knows
``eta(mu)`` (weights ``Q0``), and every ``every``-th control step's state is kept, with the
status of the MPCC's solve there. A lap that crashes keeps its states up to the crash, and the
manifest says where it crashed. Written as ``DIR/states.parquet`` and ``DIR/manifest.json``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..defaults import SOLVER
from ..model import ETA_NAMES, STATE_NAMES, eta_from_mu
from ..mpcc.identity import nlp_identity
from ..provenance import code_version, machine, now, stable_hash, write_json
from ..race import run_race
from ..scenarios import Scenario, load_with, parse_scenario
from .settings import LabelError

PAPER_MUS = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2)
"""Default frictions: 0.5 to 1.2 in steps of 0.1."""

STATES_FILE, MANIFEST_FILE = "states.parquet", "manifest.json"


def state_id(mu: float, step: int) -> str:
    """The id of the state at control step ``step`` of the lap at friction ``mu``."""
    return f"mu{mu:.2f}-k{step:05d}"


def collect(out, scenario: str = "single-surface", mus=PAPER_MUS, laps: int = 1, every: int = 2,
            solver: str = SOLVER, progress: bool = True, track: str | None = None,
            scale: float | None = None) -> dict:
    """Drive the laps, write the states and the manifest into ``out``; return the manifest.
    ``track`` and ``scale`` replace the scenario's where given (labels of another circuit)."""
    if scale is not None and not scale > 0:
        raise ValueError(f"--scale must be > 0, got {scale}")
    if every < 1 or laps < 1:
        raise ValueError(f"--every and --laps must be >= 1, got {every} and {laps}")
    if not mus or any(not 0.0 < float(m) <= 2.0 for m in mus):
        raise ValueError(f"--mu needs frictions in (0, 2], got {list(mus)}")
    out = Path(out)
    started, rows, runs = time.perf_counter(), [], []
    base = load_with(scenario, track=track, scale=scale, laps=laps, solver=solver)
    for mu in mus:
        # One surface, and the MPCC that knows it (controller.mu: it plans with eta(mu)).
        s = base.with_changes({"surface.mu": float(mu), "surface.zones": [], "controller.mu": float(mu)})
        eta = eta_from_mu(mu)
        summary, rec, _, _, driven = run_race(s, "mpcc", progress=progress)
        for k, row in enumerate(rec.rows):
            if k % every:
                continue
            obs, action = row["obs"], row["action"]
            rows.append({"id": state_id(mu, k), "mu": float(mu), "step": k, **dict(zip(STATE_NAMES, map(float, obs.state))),
                         "theta": float(obs.theta), "lap_frac": float(obs.theta / driven.length),
                         "progress": float(obs.progress), "lap": int(obs.laps),
                         **{f"eta_{n}": float(v) for n, v in zip(ETA_NAMES, eta)},
                         "mpcc_ok": bool(action.solver_ok), "mpcc_status": action.status})
        runs.append({"mu": float(mu), "completed_laps": summary["completed_laps"], "outcome": summary["outcome"],
                     "failure_m": summary["failure_m"], "crashed": summary["crashed"],
                     "crash_progress_m": summary["crash_progress_m"], "steps": summary["steps"],
                     "states": sum(1 for r in rows if r["mu"] == float(mu)), "lap_times_s": summary["lap_times_s"],
                     "solver_failures": summary["solver_failures"]})
    out.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pylist(rows)
    part = out / f".{STATES_FILE}.part"
    pq.write_table(table, part)
    part.replace(out / STATES_FILE)
    # The whole scenario, controller settings included: what the states and their labels depend on.
    settings = {"scenario": base.to_dict(), "mus": [float(m) for m in mus], "laps": laps, "every": every}
    manifest = {"kind": "admpcc states", **settings, "settings_hash": stable_hash(settings),
                "mpcc_identity": nlp_identity(base.controller.mpcc),
                "rows": len(rows), "laps_driven": runs, "code_version": code_version(), "machine": machine(),
                "created": now(), "seconds": round(time.perf_counter() - started, 1)}
    write_json(out / MANIFEST_FILE, manifest)
    return manifest


def format_collect(manifest: dict) -> str:
    """One line per friction: laps, crash, states."""
    lines = [f"{manifest['rows']} states of {manifest['scenario']['name']} "
             f"({manifest['scenario']['track']} x {manifest['scenario']['scale']}), every {manifest['every']} steps"]
    for r in manifest["laps_driven"]:
        crash = f", CRASHED at {r['crash_progress_m']:.0f} m" if r["crashed"] else ""
        lines.append(f"mu {r['mu']:.2f}: {r['completed_laps']} laps{crash}, {r['states']} states, "
                     f"{r['solver_failures']} solver failures")
    return "\n".join(lines)


def states_scenario(manifest: dict) -> Scenario:
    """The scenario a states manifest recorded. States collected before the settings tree
    recorded only its track, corridor, period and horizon (``T_h``); they read as that scenario
    with every other setting at today's defaults."""
    doc = dict(manifest["scenario"])
    if "controller" not in doc:
        doc = {k: v for k, v in doc.items() if k in ("name", "track", "scale", "half_width", "vx0", "dt", "laps")}
        doc.update(surface={}, controller={"mpcc": {"T_h": manifest["scenario"]["T_h"]}})
    return parse_scenario(doc, doc.get("name", "states"), "the states' manifest")


def read_states(states_dir) -> tuple[dict, "pa.Table"]:
    """The manifest and the table of a states folder; :class:`LabelError` naming what is wrong."""


    folder = Path(states_dir)
    manifest_path, states_path = folder / MANIFEST_FILE, folder / STATES_FILE
    for path in (states_path, manifest_path):
        if not path.is_file():
            raise LabelError(f"{path}: not found (make it with `admpcc labels collect --out {folder}`)")
    try:
        manifest = json.loads(manifest_path.read_text())
        table = pq.read_table(states_path)
    except (ValueError, OSError, pa.ArrowException) as e:
        raise LabelError(f"{folder}: cannot read the states ({type(e).__name__}: {e})") from None
    need = {"id", "mu", "theta", *STATE_NAMES, *(f"eta_{n}" for n in ETA_NAMES)}
    missing = sorted(need - set(table.column_names))
    if missing or manifest.get("kind") != "admpcc states":
        raise LabelError(f"{states_path}: not an admpcc states file (missing {', '.join(missing) or 'its manifest kind'})")
    ids = table.column("id").to_pylist()
    if len(set(ids)) != len(ids):
        raise LabelError(f"{states_path}: ids repeat")
    if not all(np.isfinite(table.column(c).to_numpy()).all() for c in ("mu", "theta", *STATE_NAMES)):
        raise LabelError(f"{states_path}: non-finite states")
    return manifest, table
