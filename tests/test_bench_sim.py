"""The NumPy competitor of ``admpcc bench sim`` (:mod:`admpcc.bench.sim`) integrates the same plant as the Rust core."""

import json
from pathlib import Path

import numpy as np

import admpcc

ROOT = Path(__file__).resolve().parents[1]


def _bench():
    from admpcc.bench import sim

    return sim


def test_numpy_plant_matches_rust_batchsim_including_blend_and_saturation():
    bench = _bench()
    track = admpcc.Track.from_csv(ROOT / "tracks" / "kart.csv")
    params = admpcc.VehicleParams()
    n, k = 5, 40
    theta = [0.0, 100.0, 200.0, 300.0, 400.0]
    x0 = np.array([track.start_state(t, v) for t, v in zip(theta, [12.0, 1.0, 10.0, 9.0, 0.3])])
    x0[3, 6] = 0.41  # near the steering stop, so the stop limits ddelta
    rng = np.random.default_rng(1)
    u = np.stack([rng.uniform(-0.1, 0.1, (n, k)), rng.uniform(-1500.0, 1500.0, (n, k))], axis=-1)
    u[1, :, 1] = 800.0  # the slow car accelerates through the kinematic blend (1.0 -> above 1.5 m/s)
    u[2, :, 0] = np.where(np.arange(k) // 10 % 2 == 0, 1.0, -1.0)  # beyond ddelta_max ...
    u[2, :, 1] = 1e4  # ... and beyond accel_max * m
    u[3, :, 0] = 0.3
    u[4, :, 1] = -2000.0  # brakes below v_stop to a standstill
    assert params.v_kin_lo < x0[1, 3] < params.v_kin_hi and x0[4, 3] < params.v_stop
    assert np.abs(u[2, :, 0]).min() > params.ddelta_max and u[2, 0, 1] > params.accel_max * params.m

    # Different surfaces per car, fixed through etas so both plants see the same eta.
    etas = np.array([admpcc.eta_from_mu(mu) for mu in (1.2, 1.0, 0.8, 1.2, 0.6)])
    rust = admpcc.BatchSim(track, x0, etas=etas, theta0=theta, params=params).rollout(u)["states"]
    numpy = bench.NumpyPlant(n, etas, params).rollout(x0, u)
    assert numpy.shape == rust.shape == (n, k + 1, 7)
    abs_d, rel_d = bench.compare(rust, numpy)
    assert rel_d <= 1e-9, (abs_d, rel_d)
    # The cases did what they are here for.
    assert rust[1, -1, 3] > params.v_kin_hi
    assert 0.0 <= rust[4, -1, 3] < 0.2 * params.v_stop  # deep in the fade of the resisting forces
    assert np.allclose(np.diff(rust[2, :11, 6]), params.ddelta_max * 0.05, rtol=0, atol=1e-12)
    assert abs(rust[3, -1, 6] - params.delta_max) < 1e-12


def test_run_returns_the_json_keys():
    result = _bench().run(ns=(4,), seconds=0.05)
    json.dumps(result)
    assert {"results", "sim_step_overhead_us", "max_abs_diff"} <= set(result)
    (row,) = result["results"]
    assert set(row) == {"n", "rust_steps_per_s", "numpy_steps_per_s", "ratio"} and row["n"] == 4
    assert row["rust_steps_per_s"] > 0 and row["numpy_steps_per_s"] > 0 and result["sim_step_overhead_us"] > 0
    assert 0.0 <= result["max_abs_diff"] < 1e-9
    assert "N" in _bench().format_table(result)
