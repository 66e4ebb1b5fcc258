"""Benchmark of the Gymnasium environments (``admpcc bench env``): env steps per second and
the time to create an environment.

One env step is one car advanced by one control period (50 ms, 10 RK4 sub-steps of the plant)
plus its observation, reward and termination. The actions are uniform random in the action
space, so cars crash often and are reset as they would be early in training: the vector env
autoresets them (``SAME_STEP``), the single env is reset by the loop, as a training loop does.
Each rate is the best of 3 windows of ``seconds / 3``. Next to every ``RaceVectorEnv`` rate is
the rate of ``BatchSim.step`` alone on the same inputs (no observation, no resets): the ceiling
the env's Python side and resets are measured against. "create" is the wall time of the
constructor and the first ``reset`` in a process that has imported ``admpcc.gym``.

The machine's 1-minute load average is recorded: timings are wall clock and fall when other
processes share the CPU.

``run()`` returns the JSON-ready result, ``format_table()`` renders it.
"""

from __future__ import annotations

import json
import os
import time

import numpy as np

from .._sim import BatchSim
from ..gym import RaceEnv, RaceVectorEnv
from ..gym.observation import to_inputs

CHUNK = 50
"""Steps per timed chunk."""


def _best_rate(step, n_cars: int, seconds: float) -> float:
    """Best of 3 windows of ``n_cars * steps / s``; ``step(i)`` makes the i-th step."""
    rates, i = [], 0
    for _ in range(3):
        t0 = time.perf_counter()
        steps = 0
        while True:
            for _ in range(CHUNK):
                step(i)
                i += 1
            steps += CHUNK
            elapsed = time.perf_counter() - t0
            if elapsed >= seconds / 3:
                break
        rates.append(n_cars * steps / elapsed)
    return max(rates)


def _timed(make):
    t0 = time.perf_counter()
    env = make()
    env.reset(seed=0)
    return env, time.perf_counter() - t0


def bench_single(actions: np.ndarray, seconds: float) -> dict:
    """``RaceEnv``: creation and steps per second (reset on every episode end)."""
    env, create = _timed(RaceEnv)
    resets = 0

    def step(i):
        nonlocal resets
        _, _, terminated, truncated, _ = env.step(actions[i % len(actions), 0])
        if terminated or truncated:
            env.reset()
            resets += 1

    rate = _best_rate(step, 1, seconds)
    return {"create_s": create, "steps_per_s": rate}


def bench_vector(n: int, actions: np.ndarray, seconds: float) -> dict:
    """``RaceVectorEnv(n)``: creation, env steps per second, resets per step, and the rate of
    ``BatchSim.step`` alone on the same inputs."""
    envs, create = _timed(lambda: RaceVectorEnv(n))
    counts = {"steps": 0, "resets": 0}

    def step(i):
        _, _, terminated, truncated, _ = envs.step(actions[i % len(actions), :n])
        counts["steps"] += 1
        counts["resets"] += int(np.count_nonzero(terminated | truncated))

    rate = _best_rate(step, n, seconds)
    s = envs.settings
    track = envs.course.track
    batch = BatchSim(track, np.tile(track.start_state(s.theta0, s.vx0), (n, 1)), theta0=[s.theta0] * n,
                            dt=s.dt, substeps=s.substeps)
    inputs = [to_inputs(a[:n], (n, 2), envs.params) for a in actions]
    raw = _best_rate(lambda i: batch.step(inputs[i % len(inputs)]), n, seconds)
    return {"n": n, "create_s": create, "steps_per_s": rate, "resets_per_step": counts["resets"] / counts["steps"],
            "batchsim_step_per_s": raw, "env_over_batchsim": rate / raw}


def run(ns=(1, 64, 1024), seconds=1.5, seed=0) -> dict:
    """Measures ``RaceEnv`` and ``RaceVectorEnv`` at each N; returns a JSON-ready dict."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, (200, max(ns), 2)).astype(np.float32)
    load_before = os.getloadavg()[0]
    single = bench_single(actions, seconds)
    vector = [bench_vector(n, actions, seconds) for n in ns]
    return {
        "single": single,
        "vector": vector,
        "load_avg_1min": [load_before, os.getloadavg()[0]],
        "cpus": os.cpu_count(),
        "note": "one env step = one car, one 50 ms control period (10 RK4 sub-steps), with observation, "
                "reward and autoreset; random actions; best of 3 windows, wall clock",
    }


def format_table(result) -> str:
    """Human-readable table of a ``run()`` result."""
    s = result["single"]
    lines = [f"RaceEnv: {s['steps_per_s']:.4g} steps/s, created in {1e3 * s['create_s']:.1f} ms",
             f"{'N':>6} {'env steps/s':>12} {'BatchSim/s':>12} {'env/raw':>8} {'resets/step':>12} {'create ms':>10}"]
    for r in result["vector"]:
        lines.append(f"{r['n']:>6} {r['steps_per_s']:>12.4g} {r['batchsim_step_per_s']:>12.4g} "
                     f"{r['env_over_batchsim']:>8.2f} {r['resets_per_step']:>12.2f} {1e3 * r['create_s']:>10.1f}")
    before, after = result["load_avg_1min"]
    lines.append(f"load average (1 min) {before:.2f} before, {after:.2f} after, on {result['cpus']} CPUs")
    lines.append(f"({result['note']})")
    return "\n".join(lines)


if __name__ == "__main__":
    import sys

    res = run()
    print(json.dumps(res, indent=2) if "--json" in sys.argv[1:] else format_table(res))
