"""Closed-loop races: a controller drives the Rust plant through a scenario (SPEC §6).

The run ends when the requested laps are done, when the car crashes (|lateral offset| beyond
the half width), when it has spun (turned against the track or driving the wrong way,
:mod:`admpcc.spin`) or, as a safety net, after the time a car crawling at 2 m/s would need. Its
``outcome`` is one of :data:`admpcc.outcome.OUTCOMES`; ``failure_m`` is the progress (metres since the start)
where a crash happened or a spin began, and ``failure_reason`` a sentence from :mod:`admpcc.crash`
or :mod:`admpcc.spin` (``crash_progress_m`` and ``crash_reason`` the same for crashes only).
Metrics: completed laps, lap times, mean ``vx``, mean and max |lateral offset|, compute time per
control step (everything the controller does), solver failures, and per surface zone the peak
friction that the controller's ``eta`` implied while the car was in it.
"""

from __future__ import annotations

import json
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ._sim import Sim, SurfaceMap, Track
from .controllers import Action, Observation, make_controller
from .crash import explain_crash, steps_from_rows
from .model import VehicleParams, effective_peak_friction
from .plots import race_plots
from .runlog import RaceLogWriter, read_log
from .scenarios import Scenario, load_with
from .spin import SpinWatch, explain_spin
from .tracks import resolve_track


def build_scenario(args) -> Scenario:
    """The scenario with the command line's overrides applied."""
    return load_with(args.scenario, track=args.track, scale=args.scale, laps=args.laps, solver=args.solver,
                     model=getattr(args, "model", None), grip=getattr(args, "grip", None))


class RaceRecorder:
    """Collects what each control step did; the summary and the logs are computed from it."""

    def __init__(self):
        self.rows: list[dict] = []

    def record(self, info: dict, action: Action, mu_true: float, eta_true: np.ndarray, t: float,
               obs: Observation | None = None) -> None:
        """One control step: the plant's ``info`` after it, the controller's ``action``, the true
        surface under the car during it, the time after it and the ``obs`` the action answered."""
        self.rows.append({"time": t, "info": info, "action": action, "mu_true": mu_true, "eta_true": eta_true,
                          "obs": obs})


def summarize(scenario: Scenario, controller_name: str, sim: Sim, surface: SurfaceMap,
              rec: RaceRecorder, params: VehicleParams, spin: SpinWatch | None = None) -> dict:
    """The metrics of SPEC §6 with the keys of ``summary.json`` (:func:`run_race` adds the learned
    controllers' ``paiml_model``, the folder of the model they used)."""
    rows = rec.rows
    vx = np.array([r["info"]["state"][3] for r in rows])
    offset = np.abs([r["info"]["lateral_offset"] for r in rows])
    compute = np.array([r["action"].timings_ms.get("total", np.nan) for r in rows])
    zones = []
    for start, end, mu in surface.zones:
        est = [effective_peak_friction(r["action"].eta, params)[2] for r in rows
               if start <= r["info"]["theta"] < end]
        zones.append({"start_m": start, "end_m": end, "mu_true": mu,
                      "mu_est_mean": float(np.mean(est)) if est else None})
    laps = sim.lap_times[: scenario.laps]
    stat = (lambda f: float(f(compute))) if compute.size else (lambda f: None)
    spun = spin is not None and spin.spun and not sim.crashed
    outcome = ("crashed" if sim.crashed else "spun" if spun else
               "completed" if sim.laps >= scenario.laps else "unfinished")
    crash_reason = (explain_crash(steps_from_rows(rows, scenario.dt), sim.track, params, scenario.half_width,
                                  scenario.controller.mpcc) if sim.crashed else None)
    spin_reason = explain_spin(steps_from_rows(rows, scenario.dt), spin.furthest_step, sim.track, params) \
        if spun else None
    return {
        "controller": controller_name,
        "scenario": scenario.name,
        "track": scenario.track,
        "scale": scenario.scale,
        "laps_requested": scenario.laps,
        "track_length_m": sim.track.length,
        "time_s": sim.time,
        "progress_m": spin.furthest if spin is not None and rows else sim.progress,
        "completed_laps": min(sim.laps, scenario.laps),
        "outcome": outcome,
        "failure_m": sim.crash_progress if sim.crashed else spin.furthest if spun else None,
        "failure_reason": crash_reason or spin_reason,
        "crashed": sim.crashed,
        "spun": spun,
        "crash_progress_m": sim.crash_progress,
        "lap_times_s": laps,
        "avg_lap_time_s": float(np.mean(laps)) if laps else None,
        "avg_vx_mps": float(vx.mean()) if vx.size else None,
        "avg_lateral_offset_m": float(offset.mean()) if offset.size else None,
        "max_lateral_offset_m": float(offset.max()) if offset.size else None,
        "compute_ms": {"mean": stat(np.mean), "median": stat(np.median),
                       "p99": stat(lambda a: np.percentile(a, 99)), "max": stat(np.max)},
        "solver_failures": int(sum(not r["action"].solver_ok for r in rows)),
        "late_steps": int(sum(r["action"].late for r in rows)),
        "deadline_ms": 1e3 * scenario.controller.deadline_s,
        "counts": _counts(rows),
        "steps": len(rows),
        "surface_zones": zones,
        "surface_changes": [c.to_dict() for c in scenario.surface_changes],
        "crash_reason": crash_reason,
    }


def _counts(rows) -> dict:
    """The controller's ``Action.counts`` added up over the run."""
    total: dict[str, int] = {}
    for r in rows:
        for k, v in r["action"].counts.items():
            total[k] = total.get(k, 0) + int(v)
    return total


def run_race(scenario: Scenario, controller_name: str = "mpcc", *, progress: bool = True,
             params: VehicleParams | None = None, on_step=None, log_path=None, controller_factory=None,
             realtime: bool = False):
    """Runs one race; returns ``(summary, recorder, sim, surface, track)``.

    ``controller_factory(track)``: builds the :class:`admpcc.controllers.Controller` for the
    scenario's track (its ``name`` is reported) instead of ``controller_name``'s registry entry.

    ``on_step(row)`` is called after every control step. With ``log_path`` the race is streamed
    to that MCAP file (:mod:`admpcc.runlog`); the controller times itself inside ``act``, so
    logging never counts as compute time.

    ``realtime``: the plant runs against the wall clock, one control period per ``dt`` of wall
    time (the loop waits for the next period; a step that overruns its period delays the next,
    counted in the summary's ``overruns``), as on a car.
    """
    params = params or VehicleParams()
    track = Track.from_csv(resolve_track(scenario.track), scale=scenario.scale)
    surface = SurfaceMap(scenario.mu, list(scenario.zones_m(track.length)))
    sim = Sim(track, surface, x0=track.start_state(0.0, scenario.vx0), theta0=0.0, params=params,
              dt=scenario.dt, half_width=scenario.half_width)
    if controller_factory is None:
        controller = make_controller(controller_name, track, scenario, params)
    else:
        controller = controller_factory(track)
        controller_name = controller.name
    rec = RaceRecorder()
    log = None if log_path is None else _open_log(log_path, scenario, controller_name, track, surface, params)
    try:
        spin, overruns = _drive(scenario, controller, sim, rec, f"{controller_name} on {scenario.name}", progress,
                                on_step, log, realtime)
        summary = summarize(scenario, controller_name, sim, surface, rec, params, spin)
        summary.update(realtime=realtime, overruns=overruns if realtime else None)
        weights = getattr(controller, "weights", None)  # the learned controllers' PaIML
        if weights is not None:
            summary["paiml_model"] = weights.model.label
        if log is not None:
            log.finish(summary)
    finally:
        if log is not None:
            log.finish()  # an interrupted race still leaves a finished, indexed file
    return summary, rec, sim, surface, track


def _open_log(path, scenario: Scenario, controller_name: str, track, surface, params):
    meta = {"controller": controller_name, "scenario": scenario.name, "track": scenario.track,
            "scale": scenario.scale, "laps": scenario.laps, "dt": scenario.dt,
            "solver": scenario.controller.mpcc.solver, "track_length_m": track.length}
    return RaceLogWriter(path, track=track, surface=surface, half_width=scenario.half_width,
                         params=params, metadata=meta)


def _drive(scenario: Scenario, controller, sim: Sim, rec: RaceRecorder, desc: str, progress: bool,
           on_step, log, realtime: bool = False) -> tuple[SpinWatch, int]:
    """The closed loop: observe, act, step the plant, record (and log) until done, crashed or
    spun; the spin watch, which says whether it spun and where, and (``realtime``) the periods
    that ran over their ``dt`` of wall time."""
    u_prev = np.zeros(2)
    obs = Observation(0.0, sim.state, sim.theta, sim.progress, 0, u_prev)
    controller.reset(obs)
    total = scenario.laps * sim.track.length
    max_steps = int(np.ceil(total / (2.0 * scenario.dt)))
    bar = _progress_bar(total, desc, progress)
    grip = getattr(controller, "grip_map", None)
    spin = SpinWatch(sim.track, scenario.dt)
    tick, overruns = time.perf_counter(), 0
    for _ in range(max_steps):
        action = controller.act(obs)
        mu_true, eta_true = sim.mu, sim.eta
        info = sim.step(action.u)
        rec.record(info, action, mu_true, eta_true, sim.time, obs)
        if log is not None:
            log.write_step(rec.rows[-1])
            if grip is not None and info["lap_completed"]:
                log.write_grip(grip)
        if on_step is not None:
            on_step(rec.rows[-1])
        spun = spin.update(info["state"], info["theta"], info["progress"])
        bar.update(max(0.0, min(spin.furthest, total) - bar.n))
        if info["crashed"] or spun or info["laps"] >= scenario.laps:
            break
        if info["lap_completed"] and scenario.surface_changes:  # the grip of the next lap
            sim.set_surface(SurfaceMap(*scenario.surface_on_lap(info["laps"] + 1, sim.track.length)))
        obs = Observation(sim.time, info["state"], info["theta"], info["progress"], info["laps"], info["applied"])
        if realtime:
            tick += scenario.dt
            wait = tick - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            else:
                overruns, tick = overruns + 1, time.perf_counter()
    if log is not None and grip is not None and not (rec.rows and rec.rows[-1]["info"]["lap_completed"]):
        log.write_grip(grip)  # where the race ended off the line
    bar.close()
    return spin, overruns


def _progress_bar(total: float, desc: str, enabled: bool):
    return tqdm(total=total, desc=desc, unit="m", disable=not enabled, file=sys.stderr, mininterval=0.5,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f} m [{elapsed}<{remaining}]")


_REASON = {"crashed": "crash reason", "spun": "spin reason"}


def _ending(s: dict) -> str:
    """What the laps line adds for a race that did not end well."""
    if s["outcome"] in ("crashed", "spun"):
        return f"  {s['outcome'].upper()} at {s['failure_m']:.1f} m"
    return "  UNFINISHED (too slow)" if s["outcome"] == "unfinished" else ""


def format_summary(s: dict) -> str:
    def num(v, fmt="{:.3f}"):
        return "-" if v is None else fmt.format(v)

    lines = [
        f"controller        {s['controller']}",
        f"scenario          {s['scenario']}  ({s['track']} x {s['scale']})",
        f"laps              {s['completed_laps']}/{s['laps_requested']}" + _ending(s),
        f"lap times [s]     {', '.join(f'{t:.2f}' for t in s['lap_times_s']) or '-'}",
        f"mean vx [m/s]     {num(s['avg_vx_mps'])}",
        f"|offset| [m]      mean {num(s['avg_lateral_offset_m'])}, max {num(s['max_lateral_offset_m'])}",
        f"compute [ms]      mean {num(s['compute_ms']['mean'], '{:.2f}')}, median {num(s['compute_ms']['median'], '{:.2f}')}, "
        f"p99 {num(s['compute_ms']['p99'], '{:.2f}')}, max {num(s['compute_ms']['max'], '{:.2f}')}",
        f"solver failures   {s['solver_failures']} of {s['steps']} steps",
        f"late steps        {s['late_steps']} of {s['steps']} (deadline {s['deadline_ms']:.0f} ms)",
    ]
    if s.get("failure_reason"):
        lines += textwrap.wrap(s["failure_reason"], 100, initial_indent=f"{_REASON[s['outcome']]:<18}",
                               subsequent_indent=" " * 18)
    lines += [f"{k.replace('_', ' '):<17} {v} of {s['steps']} steps" for k, v in s.get("counts", {}).items()]
    if s.get("paiml_model"):
        lines.append(f"paiml model       {s['paiml_model']}")
    for z in s["surface_zones"]:
        lines.append(f"zone {z['start_m']:.0f}-{z['end_m']:.0f} m   mu {z['mu_true']:.2f}, controller's estimate "
                     f"{num(z['mu_est_mean'])}")
    return "\n".join(lines)


def main(args) -> int:
    """``admpcc race``: run, print the summary table, write ``OUT/summary.json``, the log
    ``OUT/run.mcap`` and the plots ``OUT/*.png``."""
    out = Path(args.out)
    try:
        scenario = build_scenario(args)
        out.mkdir(parents=True, exist_ok=True)
        summary, *_ = run_race(scenario, args.controller, progress=not args.quiet, log_path=out / "run.mcap",
                               realtime=args.realtime)
    except (LookupError, ValueError, OSError) as e:
        print(f"admpcc race: {e}", file=sys.stderr)
        return 2
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(format_summary(summary))

    pngs = race_plots(read_log(out / "run.mcap"), out)
    print(f"wrote {out / 'summary.json'}, {out / 'run.mcap'} and {len(pngs)} plots ({', '.join(p.name for p in pngs)})")
    return 0
