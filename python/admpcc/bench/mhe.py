"""Benchmark of the MHE update (``admpcc.estimation.MHE.update``) over a closed-loop lap.

The lap is the project's kart track with its default slippery zones (scenario ``kart-multi``),
driven on the Rust plant by a cheap pure-pursuit driver that slows for curvature, so the tyres
see straights, limit corners and friction changes as in a race. The states and the inputs the
plant applied are recorded first (not timed); then one MHE replays them, and each ``update`` (one
control period: window push and the Gauss-Newton iterations) is timed with ``perf_counter``.
Timings are wall clock and noisy when other processes share the CPU.

``run()`` returns the JSON-ready result, ``format_table()`` renders it; ``admpcc bench mhe``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from .._sim import Sim, SurfaceMap, Track
from ..estimation import MHE, MHEConfig
from ..model import VehicleParams
from ..scenarios import load_scenario
from ..tracks import resolve_track

TARGET_MEDIAN_MS = 1.0


def record_lap(scenario_name: str = "kart-multi", v_max: float = 18.0, a_lat: float = 6.0):
    """States (n+1, 7) and applied inputs (n, 2) of one lap of the pure-pursuit driver."""
    sc = load_scenario(scenario_name)
    track = Track.from_csv(resolve_track(sc.track), scale=sc.scale)
    surface = SurfaceMap(sc.mu, list(sc.zones_m(track.length)))
    sim = Sim(track, surface, x0=track.start_state(0.0, sc.vx0), theta0=0.0, dt=sc.dt,
                     half_width=1e3)
    p = VehicleParams()
    ref = track.export()
    states, inputs = [sim.state], []
    while sim.laps < 1 and len(inputs) < 20000:
        x, theta = sim.state, sim.theta
        look = max(4.0, 0.5 * x[3])
        tx, ty, *_ = track.point((theta + look) % track.length)
        heading = np.arctan2(ty - x[1], tx - x[0]) - x[2]
        delta_ref = np.arctan2(2.0 * p.L * np.sin(heading), look)
        # Speed from the sharpest curvature in the next 30 m, so the car corners near a_lat.
        ahead = (ref["theta"] - theta) % track.length < 30.0
        v_ref = min(v_max, np.sqrt(a_lat / max(np.max(np.abs(ref["kappa"][ahead])), 1e-3)))
        info = sim.step([(delta_ref - x[6]) / sc.dt, p.m * 2.0 * (v_ref - x[3])])
        states.append(info["state"])
        inputs.append(info["applied"])
    return np.array(states), np.array(inputs), sc


def run(T: int = 10, c: float = 0.8, sigma: float = 1.0, iters: int | None = None) -> dict:
    """Median and p99 update time (ms) of an MHE with window ``T`` over one recorded lap."""
    states, inputs, sc = record_lap()
    extra = {} if iters is None else {"iters": iters}
    mhe = MHE(MHEConfig(T=T, c=c, sigma=sigma, **extra))
    for x, u in zip(states[:T], np.vstack([np.zeros(2), inputs[: T - 1]])):
        mhe.update(x, u)  # warm-up: imports, caches, a full window
    mhe.reset()
    times, mus = [], []
    u_prev = np.zeros(2)
    for k, x in enumerate(states):
        t0 = time.perf_counter()
        mhe.update(x, u_prev)
        times.append(time.perf_counter() - t0)
        mus.append(mhe.effective_mu)
        if k < len(inputs):
            u_prev = inputs[k]
    ms = 1e3 * np.array(times)
    return {
        "T": T, "c": c, "sigma": sigma, "iters": mhe.iters, "updates": len(ms),
        "scenario": sc.name, "median_ms": float(np.median(ms)),
        "p99_ms": float(np.percentile(ms, 99)), "mean_ms": float(np.mean(ms)),
        "max_ms": float(np.max(ms)), "target_median_ms": TARGET_MEDIAN_MS,
        "mu_est_range": [float(min(mus)), float(max(mus))],
    }


def format_table(result: dict) -> str:
    r = result
    ok = "ok" if r["median_ms"] <= r["target_median_ms"] else "ABOVE TARGET"
    return "\n".join([
        f"MHE update over one lap of {r['scenario']} ({r['updates']} updates)",
        f"window T={r['T']}, c={r['c']}, sigma={r['sigma']}, {r['iters']} Gauss-Newton iterations max",
        f"median {r['median_ms']:.3f} ms ({ok}: target <= {r['target_median_ms']:.1f} ms), "
        f"p99 {r['p99_ms']:.3f} ms, mean {r['mean_ms']:.3f} ms, max {r['max_ms']:.3f} ms",
        f"effective mu estimate over the lap: {r['mu_est_range'][0]:.3f} .. {r['mu_est_range'][1]:.3f}",
    ])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--T", type=int, default=10)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    result = run(T=args.T)
    print(json.dumps(result, indent=2) if args.json else format_table(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
