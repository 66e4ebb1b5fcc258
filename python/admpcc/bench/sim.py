"""Benchmark of the Rust plant (``admpcc.BatchSim``) against a vectorised NumPy plant.

Both integrate the same car (SPEC §1, with the low-speed kinematic blend of
``rust/sim/src/vehicle.rs``): each control step of ``dt`` saturates ``u`` and holds it for
``substeps`` RK4 sub-steps, each followed by ``vx >= 0`` and ``|delta| <= delta_max``. One
"step" below is one RK4 sub-step of one car. The Rust ``BatchSim`` also projects every car onto
the track once per control step (progress, offset, crash); the NumPy competitor only integrates,
so the comparison slightly favours NumPy.

The inputs of the rollouts come from a simple path-following controller run once in closed loop
on the NumPy plant (not timed): replayed open loop on either plant they keep the cars on the
track and above the blend speeds, so the Rust projection stays on its cheap local search, as in
real use. Timings are wall clock and noisy when other processes share the CPU.

``run()`` returns the JSON-ready result, ``format_table()`` renders it; ``admpcc bench sim``.
"""

from __future__ import annotations

import json
import time

import numpy as np

from .._sim import BatchSim, Sim, Track
from ..model import VehicleParams, eta_from_mu
from ..tracks import resolve_track

TRACK = resolve_track("kart")
# Internal row i holds state component _ORDER[i]: phi and delta sit side by side so one np.sin and
# one np.cos call serve both.
_ORDER = np.array([0, 1, 3, 4, 5, 2, 6])


class NumpyPlant:
    """N cars as a (7, N) structure of arrays; every buffer is allocated once.

    ``eta`` is one (7,) vector for all cars or an (N, 7) array. Transcendentals agree with the
    Rust core's own polynomials to about 1 ulp, so trajectories agree to ~1e-12, not bit for bit.
    """

    def __init__(self, n, eta, params=None, dt=0.05, substeps=10):
        p = params or VehicleParams()
        self.p, self.n, self.dt, self.substeps = p, n, dt, substeps
        self.h = dt / substeps
        e = np.asarray(eta, dtype=float).reshape(-1, 7).T  # (7, 1) broadcasts, (7, N) per car
        # Tyre coefficients stacked per axle (row 0 front, row 1 rear) to halve the ufunc calls.
        self.B, self.C, self.D = (np.ascontiguousarray(e[[i, j]]) for i, j in ((5, 2), (4, 1), (3, 0)))
        self.Ca = np.ascontiguousarray(e[6])
        L = p.lf + p.lr
        self.L, self.fa_max = L, p.accel_max * p.m
        self.Fz = np.array([[p.m * p.g * p.lr / L], [p.m * p.g * p.lf / L]])
        self.lever = np.array([[p.lf], [p.lr]])
        self.vfloor = 0.1 * max(p.v_kin_lo, 0.1)
        z = lambda *s: np.zeros(s)  # noqa: E731
        self.x, self.xs = z(7, n), z(7, n)
        self.k = [z(7, n) for _ in range(4)]
        # Row views made once: indexing a row per ufunc call costs more than the call at small N.
        self._rows = {id(b): tuple(b) for b in (self.x, self.xs, *self.k)}
        self._angles = {id(b): b[5:7] for b in (self.x, self.xs)}
        self.a, self.sn, self.cs = z(2, n), z(2, n), z(2, n)
        self._a_rows, self._sc = tuple(self.a), (tuple(self.sn), tuple(self.cs))
        self.t, self.t2, self.fx = z(n), z(n), z(n)
        self.u0, self.fa, self.drive, self.drive_c = z(n), z(n), z(n), z(n)

    def set_state(self, x0):
        self.x[...] = np.asarray(x0, dtype=float)[:, _ORDER].T

    @property
    def state(self):
        out = np.empty((self.n, 7))
        out[:, _ORDER] = self.x.T
        return out

    def _f(self, x, k):
        """k = f(x, u; eta) for the held input of this control step (products in the Rust order)."""
        p, a, t, t2, fx, mul = self.p, self.a, self.t, self.t2, self.fx, np.multiply
        (_, _, vx, vy, r, _, delta), k = self._rows[id(x)], self._rows[id(k)]
        a0, a1 = self._a_rows
        np.sin(self._angles[id(x)], out=self.sn)
        np.cos(self._angles[id(x)], out=self.cs)
        (sphi, sd), (cphi, cd) = self._sc
        # Slip angles: vx > 0 after the floor, so atan of the quotient equals atan2.
        mul(self.lever, r, out=a)
        a0 += vy
        a1 -= vy
        np.arctan(np.divide(a, np.maximum(vx, self.vfloor, out=t), out=a), out=a)
        np.subtract(delta, a0, out=a0)
        np.sin(mul(np.arctan(mul(a, self.B, out=a), out=a), self.C, out=a), out=a)
        ffy, fry = mul(mul(a, self.D, out=a), self.Fz, out=a)
        np.subtract(mul(vx, cphi, out=k[0]), mul(vy, sphi, out=t), out=k[0])
        np.add(mul(vx, sphi, out=k[1]), mul(vy, cphi, out=t), out=k[1])
        vmin = vx.min()
        mul(mul(vx, p.Cr2, out=t), vx, out=t)
        if vmin >= p.v_stop:  # stop == 1 everywhere: max(d,0) + (min(d,0) - Cr0) == d - Cr0 exactly
            np.subtract(self.drive_c, t, out=fx)
        else:
            stop = _smoothstep(vx / p.v_stop)
            fx[...] = np.maximum(self.drive, 0) + stop * (np.minimum(self.drive, 0) - p.Cr0) - t
        np.subtract(fx, mul(ffy, sd, out=t2), out=k[2])
        np.divide(np.add(k[2], mul(mul(vy, p.m, out=t), r, out=t), out=k[2]), p.m, out=k[2])
        np.add(fry, mul(ffy, cd, out=t2), out=k[3])
        np.divide(np.subtract(k[3], mul(mul(vx, p.m, out=t), r, out=t), out=k[3]), p.m, out=k[3])
        np.subtract(mul(t2, p.lf, out=t2), mul(fry, p.lr, out=t), out=k[4])
        np.divide(k[4], p.Iz, out=k[4])
        np.copyto(k[5], r)
        np.copyto(k[6], self.u0)
        if vmin < p.v_kin_hi:  # some car is in the blend; w == 1 elsewhere leaves k unchanged
            w = _smoothstep((vx - p.v_kin_lo) / (p.v_kin_hi - p.v_kin_lo))
            tan_d, inv_tau = sd / cd, 1.0 / p.tau_kin
            kin = (fx / p.m, (p.lr * vx * tan_d / self.L - vy) * inv_tau, (vx * tan_d / self.L - r) * inv_tau)
            for i, kk in zip((2, 3, 4), kin):
                k[i][...] = w * k[i] + (1.0 - w) * kk

    def step(self, u):
        """One control step with raw inputs ``u`` (2, N): saturate as ``Car::saturate``, then RK4."""
        p, x, xs, (k1, k2, k3, k4), h = self.p, self.x, self.xs, self.k, self.h
        vx, delta = self._rows[id(x)][2], self._rows[id(x)][6]
        lo = np.maximum(-p.ddelta_max, (-p.delta_max - delta) / self.dt)
        hi = np.minimum(p.ddelta_max, (p.delta_max - delta) / self.dt)
        np.clip(u[0], np.minimum(lo, hi), np.maximum(lo, hi), out=self.u0)
        np.clip(u[1], -self.fa_max, self.fa_max, out=self.fa)
        np.subtract(np.multiply(self.Ca, self.fa, out=self.drive), p.Cr0, out=self.drive_c)
        for _ in range(self.substeps):
            self._f(x, k1)
            for kin, kout, c in ((k1, k2, 0.5 * h), (k2, k3, 0.5 * h), (k3, k4, h)):
                np.add(x, np.multiply(kin, c, out=xs), out=xs)
                self._f(xs, kout)
            k2 *= 2.0  # x + h/6 (k1 + 2 k2 + 2 k3 + k4), summed in the Rust order
            k2 += k1
            k3 *= 2.0
            k2 += k3
            k2 += k4
            k2 *= h / 6.0
            x += k2
            np.maximum(vx, 0.0, out=vx)
            np.minimum(np.maximum(delta, -p.delta_max, out=delta), p.delta_max, out=delta)

    def rollout(self, x0, u):
        """States (N, K+1, 7) from ``x0`` (N, 7) under ``u`` (N, K, 2), like ``BatchSim.rollout``."""
        uk = np.ascontiguousarray(np.transpose(u, (1, 2, 0)))
        rec = np.empty((uk.shape[0] + 1, 7, self.n))
        self.set_state(x0)
        rec[0] = self.x
        for i in range(uk.shape[0]):
            self.step(uk[i])
            rec[i + 1] = self.x
        out = np.empty((self.n, uk.shape[0] + 1, 7))
        out[..., _ORDER] = rec.transpose(2, 0, 1)
        return out


def _smoothstep(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _profile(track):
    """Centre-line grid and a speed profile that brakes 60 m ahead of each curve."""
    g = track.export()
    grid = {key: np.asarray(g[key]) for key in ("theta", "x", "y", "phi", "kappa")}
    ahead = int(round(60.0 / (track.length / len(grid["x"]))))
    kmax = np.max([np.abs(np.roll(grid["kappa"], -j)) for j in range(0, ahead, 4)], axis=0)
    grid["vref"] = np.clip(np.sqrt(5.0 / np.maximum(kmax, 1e-6)), 9.0, 14.0)
    return grid


def start_states(track, n, rng):
    """Cars spread along the track (theta in [0, L)) on the centre line at 9-14 m/s (below the
    profile's speed there), already steered into any curve they start in."""
    g = _profile(track)
    theta = track.length * np.arange(n) / n
    vx = np.minimum(rng.uniform(9.0, 14.0, n), np.interp(theta, g["theta"], g["vref"]))
    kap = np.interp(theta, g["theta"], g["kappa"])
    x0 = np.array([track.start_state(t, v) for t, v in zip(theta, vx)])
    x0[:, 5], x0[:, 6] = vx * kap, np.arctan(VehicleParams().L * kap)
    return x0, theta


def track_inputs(track, plant, x0, k, ddelta_max=0.38, fa_max=1500.0):
    """Inputs (N, K, 2) of a Stanley-like path follower on the speed profile, run in closed loop
    on ``plant`` from ``x0``; only used to make replayable inputs. The hairpins (10 m radius) need
    steering rates near the 0.4 rad/s actuator limit, so ddelta is capped just below it."""
    g = _profile(track)
    gx, gy, gphi, kap, vref = (g[key] for key in ("x", "y", "phi", "kappa", "vref"))
    m, ds, L = len(gx), track.length / len(gx), plant.L
    plant.set_state(x0)
    x = plant.state
    idx = np.argmin((gx[:, None] - x[:, 0]) ** 2 + (gy[:, None] - x[:, 1]) ** 2, axis=0)
    win = np.arange(-3, 30)
    u = np.empty((plant.n, k, 2))
    for i in range(k):
        cand = (idx[:, None] + win) % m
        idx = cand[np.arange(plant.n), np.argmin((gx[cand] - x[:, :1]) ** 2 + (gy[cand] - x[:, 1:2]) ** 2, axis=1)]
        sp, cp = np.sin(gphi[idx]), np.cos(gphi[idx])
        e_lat = -(x[:, 0] - gx[idx]) * sp + (x[:, 1] - gy[idx]) * cp
        e_psi = np.angle(np.exp(1j * (x[:, 2] - gphi[idx])))
        look = (idx + np.round(0.5 * x[:, 3] / ds).astype(int)) % m
        cmd = np.arctan(L * kap[look]) - e_psi - np.arctan(0.8 * e_lat / np.maximum(x[:, 3], 1.0))
        u[:, i, 0] = np.clip((cmd - x[:, 6]) / 0.15, -ddelta_max, ddelta_max)
        u[:, i, 1] = np.clip(plant.p.m * (vref[idx] - x[:, 3]), -fa_max, fa_max)
        plant.step(np.ascontiguousarray(u[:, i].T))
        x = plant.state
    return u


def compare(states_rust, states_numpy):
    """(max abs difference, max difference relative to max(1, |value|))."""
    d = np.abs(states_rust - states_numpy)
    return float(d.max()), float((d / np.maximum(1.0, np.abs(states_rust))).max())


def _best_rate(fn, steps, seconds):
    """Best of 3 measurements of ``steps`` per second; ``fn(reps)`` runs reps chunks, returns s."""
    t1 = fn(1)
    reps = max(1, int(round(seconds / max(t1, 1e-9))))
    rates = [steps / t1] if reps == 1 else []  # a single-chunk calibration is a measurement too
    return max(rates + [reps * steps / fn(reps) for _ in range(3 - len(rates))])


def _sim_step_us(track, substeps, calls=20000, chunk=40):
    """Mean wall time of ``Sim.step(u)``; the car is reset every ``chunk`` calls (untimed) so it
    stays on the main straight and the projection stays local."""
    x0 = track.start_state(0.0, 10.0)
    sim = Sim(track, x0=x0, theta0=0.0, substeps=substeps)
    u, total = (0.0, 0.0), 0.0
    for _ in range(calls // chunk):
        sim.reset(x0, 0.0)
        t0 = time.perf_counter()
        for _ in range(chunk):
            sim.step(u)
        total += time.perf_counter() - t0
    return 1e6 * total / (calls // chunk * chunk)


def run(ns=(1, 64, 1024), seconds=0.5, check=True, k_chunk=200, tol=1e-9, seed=0):
    """Measures both plants at each N and checks they agree; returns a JSON-ready dict."""
    track, params = Track.from_csv(TRACK), VehicleParams()
    eta = np.asarray(eta_from_mu(1.2))
    rng = np.random.default_rng(seed)
    results, diffs, crashed, parallel = [], [0.0], [], []
    for n in ns:
        x0, theta0 = start_states(track, n, rng)
        plant = NumpyPlant(n, eta, params)
        u = track_inputs(track, plant, x0, k_chunk)
        etas = np.tile(eta, (n, 1))
        new = lambda: BatchSim(track, x0, etas=etas, theta0=list(theta0), params=params)  # noqa: E731
        if check:
            out = new().rollout(u)
            abs_d, rel_d = compare(out["states"], plant.rollout(x0, u))
            if not rel_d <= tol:
                raise AssertionError(f"N={n}: Rust and NumPy plants differ by {rel_d:.3e} (> {tol})")
            diffs.append(abs_d)
            crashed.append(float(np.mean(out["crashed"][:, -1])))

        cpu_wall = [0.0, 0.0]  # process CPU time over wall time shows how many threads ran

        def rust(reps):
            total = 0.0
            for _ in range(reps):
                sim = new()  # construction (one projection per car) is not timed
                c0, t0 = time.process_time(), time.perf_counter()
                sim.rollout(u)
                total += time.perf_counter() - t0
                cpu_wall[0] += time.process_time() - c0
            cpu_wall[1] += total
            return total

        def numpy(reps):
            t0 = time.perf_counter()
            for _ in range(reps):
                plant.rollout(x0, u)
            return time.perf_counter() - t0

        steps = n * k_chunk * plant.substeps
        r, q = _best_rate(rust, steps, seconds), _best_rate(numpy, steps, seconds)
        results.append({"n": n, "rust_steps_per_s": r, "numpy_steps_per_s": q, "ratio": r / q})
        parallel.append(cpu_wall[0] / cpu_wall[1])
    t10, t1 = _sim_step_us(track, 10), _sim_step_us(track, 1)
    return {
        "results": results,
        "sim_step_overhead_us": t10,
        "max_abs_diff": max(diffs) if check else None,
        "sim_step_us": t10,
        "sim_step_substeps1_us": t1,
        # Per-call cost left when the integration is taken out: binding, input parsing, result
        # dict, saturation and the track projection.
        "sim_step_fixed_us": t1 - (t10 - t1) / 9.0,
        "rust_cpu_per_wall": parallel,  # per N; rayon uses every core it gets
        "crashed_fraction": max(crashed) if crashed else None,
        "steps_per_rollout": k_chunk,
        "note": "one step = one RK4 sub-step of one car; Rust BatchSim also projects each car onto "
                "the track every control step, the NumPy plant only integrates",
    }


def format_table(result):
    """Human-readable table of a ``run()`` result."""
    lines = [f"{'N':>6} {'Rust steps/s':>14} {'NumPy steps/s':>14} {'ratio':>8}"]
    for r in result["results"]:
        lines.append(f"{r['n']:>6} {r['rust_steps_per_s']:>14.4g} {r['numpy_steps_per_s']:>14.4g} {r['ratio']:>8.1f}")
    lines.append("Rust CPU time / wall time per N (threads in use): "
                 + ", ".join(f"{r['n']}: {c:.2f}" for r, c in zip(result["results"], result["rust_cpu_per_wall"])))
    lines.append(f"Sim.step (1 car, 10 sub-steps): {result['sim_step_us']:.2f} us/call; "
                 f"1 sub-step: {result['sim_step_substeps1_us']:.2f} us; "
                 f"fixed per call: {result['sim_step_fixed_us']:.2f} us")
    if result["max_abs_diff"] is not None:
        lines.append(f"max |Rust - NumPy| over {result['steps_per_rollout']} control steps: "
                     f"{result['max_abs_diff']:.2e}; cars off track at the end: {result['crashed_fraction']:.0%}")
    lines.append(f"({result['note']}; timings are wall clock, best of 3)")
    return "\n".join(lines)


if __name__ == "__main__":
    import sys

    res = run()
    print(json.dumps(res, indent=2) if "--json" in sys.argv[1:] else format_table(res))
