"""Closed-loop timing of the MPCC: IPOPT (reference) beside FATROP (fast path).

Each solver drives its own closed loop over ``laps`` laps from ``theta = 0`` on the centre line;
the time of every ``MPCC.solve`` call (all the controller does per period) is recorded.

    run(track.export(), laps=1) -> {"ipopt": {...}, "fatrop": {...}, "T_h": 20}

``plant(x, u) -> x_next`` advances the car one period (default: the CasADi model with 10 RK4
sub-steps, the Rust simulator's default); a stateful simulator should be reset to ``x`` first.
``project(x, theta_prev) -> theta`` is the local progress search (default: the reference path's).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .._sim import Sim, Track
from ..model import ReferencePath, eta_from_mu
from ..model.twin import build_model
from ..mpcc import MPCC, MPCCConfig
from ..diff.check import PAPER_TRACK
from ..tracks import resolve_real_track


def _closed_loop(mpcc, ref, plant, project, laps, vx0, eta, max_steps):
    xc, yc, phi = ref.pose(0.0)
    x, theta = np.array([xc, yc, phi, vx0, 0.0, 0.0, 0.0]), 0.0
    mpcc.reset(x, theta)
    times, speeds, lap_times, crashed, steps = [], [], [], False, 0
    while len(lap_times) < laps and steps < max_steps:
        res = mpcc.solve(x, theta, eta=eta)
        times.append(res.solve_time_s)
        x = np.asarray(plant(x, res.u0), dtype=float)
        steps += 1
        new_theta = project(x, theta)
        if new_theta < theta - ref.length / 2:  # crossed the start line
            lap_times.append(steps * mpcc.config.dt - sum(lap_times))
        theta = new_theta
        speeds.append(x[3])
        cx, cy, cphi, sphi, wl, wr = ref.evaluate(theta)
        offset = cphi * (x[1] - cy) - sphi * (x[0] - cx)  # positive to the left
        if not np.all(np.isfinite(x)) or offset > wl or -offset > wr:
            crashed = True
            break
    ms = 1e3 * np.array(times)
    return {
        "median_ms": float(np.median(ms)),
        "p99_ms": float(np.percentile(ms, 99)),
        "mean_ms": float(ms.mean()),
        "max_ms": float(ms.max()),
        "failures": int(mpcc.failures),
        "steps": steps,
        "laps": len(lap_times),
        "lap_times_s": lap_times,
        "mean_vx": float(np.mean(speeds)),
        "crashed": crashed,
    }


def run(track_export: dict | None = None, laps: int = 1, plant=None, project=None,
        solvers=("ipopt", "fatrop"), mu: float = 1.2, vx0: float = 10.0,
        half_width: float | None = 4.0, config: MPCCConfig | None = None,
        max_steps: int | None = None) -> dict:
    """Time the MPCC over ``laps`` closed-loop laps per solver (paper scenario defaults).

    Without ``track_export`` the paper track (Oschersleben x 0.25, found as ``admpcc diff check``
    finds it: :func:`admpcc.tracks.resolve_real_track`) is driven on the Rust plant.
    ``half_width`` overrides the export's widths for the MPCC and the crash check alike (the paper
    scenario uses 4 m); ``None`` keeps the track's own widths.
    """
    eta = eta_from_mu(mu)
    if track_export is None:
        track_export, plant, project = _paper_track(eta)
    ref = ReferencePath.from_export(track_export, half_width=half_width)
    if plant is None:
        fine = build_model(M=10)

        def plant(x, u):
            return fine.step(x, u, eta).full().ravel()

    if project is None:
        def project(x, theta_prev):
            return ref.project(x[0], x[1], theta_prev)

    base = MPCCConfig() if config is None else config
    # A lap below 3 m/s on average counts as stuck.
    max_steps = int(laps * ref.length / 3.0 / base.dt) if max_steps is None else max_steps
    out: dict = {"T_h": base.T_h}
    for name in solvers:
        out[name] = _closed_loop(MPCC(ref, replace(base, solver=name)), ref, plant, project,
                                 laps, vx0, eta, max_steps)
    return out


def _paper_track(eta):
    """Export, Rust plant and Rust projection of Oschersleben x 0.25."""

    track = Track.from_csv(resolve_real_track(PAPER_TRACK), scale=0.25)
    sim = Sim(track)
    sim.set_eta(eta)

    def plant(x, u):
        sim.reset(x)
        return sim.step(u)["state"]

    return track.export(), plant, lambda x, th: track.project(float(x[0]), float(x[1]), th)


def format_table(result: dict) -> str:
    lines = [f"MPCC per-step solve time, closed-loop lap of Oschersleben x 0.25, T_h = {result['T_h']}",
             f"{'solver':<8} {'median ms':>10} {'p99 ms':>8} {'max ms':>8} {'failures':>9} {'laps':>5}  lap times s"]
    for name in ("ipopt", "fatrop"):
        if name in result:
            r = result[name]
            lines.append(f"{name:<8} {r['median_ms']:>10.2f} {r['p99_ms']:>8.2f} {r['max_ms']:>8.2f} "
                         f"{r['failures']:>9d} {r['laps']:>5d}  {', '.join(f'{t:.2f}' for t in r['lap_times_s'])}")
    return "\n".join(lines)
