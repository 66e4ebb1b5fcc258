"""Time of one PaIML prediction of all three weights, online as the controllers call it.

``PaIMLModel.predict`` (clamping, three boosters with ``inplace_predict`` on one thread, the
box) on feature vectors drawn within the model's training ranges, and the same with the
feature function in front (:class:`admpcc.paiml.WeightPredictor`, what a control step pays).

    run() -> {"median_us", "p99_us", "with_features_median_us", "with_features_p99_us", ...}
"""

from __future__ import annotations

import time

import numpy as np

from ..defaults import ETA_GT
from ..paiml import PaIMLModel, WeightPredictor


def run(model=None, n: int = 3000, seed: int = 0) -> dict:
    m = PaIMLModel.load(model)
    rng = np.random.default_rng(seed)
    feats = rng.uniform(m.lo, m.hi, size=(n, m.lo.size))
    predictor = WeightPredictor(m)
    x = np.zeros(7)
    times = {"plain": [], "features": []}
    for f in feats:
        t0 = time.perf_counter()
        m.predict(f)
        t1 = time.perf_counter()
        x[3], x[4], x[6] = f[2], f[3], 0.05
        predictor(x, f[4], ETA_GT)
        t2 = time.perf_counter()
        times["plain"].append(t1 - t0)
        times["features"].append(t2 - t1)
    us = {k: 1e6 * np.asarray(v[100:]) for k, v in times.items()}  # the first calls warm the caches
    return {"median_us": float(np.median(us["plain"])), "p99_us": float(np.percentile(us["plain"], 99)),
            "with_features_median_us": float(np.median(us["features"])),
            "with_features_p99_us": float(np.percentile(us["features"], 99)),
            "predictions": int(us["plain"].size), "trees": m.sidecar["training"]["trees"],
            "depth": m.sidecar["training"]["depth"], "model": str(model or "shipped")}


def format_table(r: dict) -> str:
    return (f"PaIML, 3 weights ({r['trees']} trees of depth {r['depth']} each, {r['model']} model): "
            f"median {r['median_us']:.1f} us, p99 {r['p99_us']:.1f} us; with the features "
            f"median {r['with_features_median_us']:.1f} us, p99 {r['with_features_p99_us']:.1f} us "
            f"({r['predictions']} predictions)")
