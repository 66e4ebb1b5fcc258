"""``admpcc paiml train``: one XGBoost regressor of ``log q`` per weight, from label sets.

Training rows: the labels with ``status == "ok"`` and, unless ``include_invalid``, ``valid``
(the label's ``q`` neither crashed the real closed loop nor lost progress against ``Q0``,
:mod:`admpcc.labels.task`). Targets: ``log q`` (the weights span orders of magnitude and
Algorithm 1 moves them multiplicatively). Validation, stored in the sidecar and printed:
leave-one-friction-out (train on every other ``mu``, test on this one) and 5-fold (seeded),
RMSE in ``log q`` and R² per weight.
"""

from __future__ import annotations

import numpy as np

from ..provenance import code_version, machine, now, stable_hash
from .features import FEATURE_SETS
from .model import FORMAT, TRANSFORM, WEIGHTS, PaIMLModel, default_box, xgboost_version

TREES, DEPTH, LEARNING_RATE = 100, 6, 0.3
"""The paper's 100 trees of depth 6; XGBoost's default learning rate."""


def load_rows(labels_dirs, feature_set: str = "paper", include_invalid: bool = False):
    """``(X, log Q, mu, sources)`` of the usable rows of the label sets in ``labels_dirs``."""
    from ..labels.settings import LabelError
    from ..labels.store import LabelStore

    names = FEATURE_SETS[feature_set]
    xs, ys, mus, sources = [], [], [], []
    for folder in labels_dirs:
        store = LabelStore(folder)
        manifest, table = store.manifest(), store.table()
        if manifest is None or table is None:
            raise LabelError(f"{folder}: no label set here")
        rows = [r for r in table.to_pylist() if r["status"] == "ok" and (include_invalid or r["valid"])]
        xs += [[r[f"f_{n}"] for n in names] for r in rows]
        ys += [[np.log(r[w]) for w in WEIGHTS] for r in rows]
        mus += [r["mu"] for r in rows]
        sources.append({"path": str(folder), "manifest_hash": stable_hash(manifest),
                        "settings_hash": manifest["settings_hash"], "rows": table.num_rows, "rows_used": len(rows)})
    if len(xs) < 10:
        raise LabelError(f"only {len(xs)} usable labels in {', '.join(map(str, labels_dirs))}: need 10 at least")
    return np.array(xs), np.array(ys), np.array(mus), sources


def fit(X, Y, trees: int = TREES, depth: int = DEPTH, learning_rate: float = LEARNING_RATE, seed: int = 0):
    """One booster per column of ``Y``."""
    import xgboost

    params = {"max_depth": depth, "eta": learning_rate, "objective": "reg:squarederror", "nthread": 1,
              "seed": seed, "tree_method": "hist"}
    return [xgboost.train(params, xgboost.DMatrix(X, label=Y[:, j]), num_boost_round=trees)
            for j in range(Y.shape[1])]


def _scores(Y, P) -> dict:
    err = P - Y
    sst = np.sum((Y - Y.mean(axis=0)) ** 2, axis=0)
    r2 = np.where(sst > 0, 1 - np.sum(err**2, axis=0) / np.where(sst > 0, sst, 1), np.nan)
    return {w: {"rmse_log": float(np.sqrt(np.mean(err[:, j] ** 2))), "r2": float(r2[j])}
            for j, w in enumerate(WEIGHTS)}


def _predict(boosters, X):
    import xgboost

    d = xgboost.DMatrix(X)
    return np.column_stack([b.predict(d) for b in boosters])


def validate(X, Y, mu, folds: int = 5, **fit_args) -> dict:
    """Leave-one-friction-out and ``folds``-fold scores (module docstring)."""
    lofo = {}
    for m in sorted(set(mu)):
        test = np.isclose(mu, m)
        if test.all():
            continue
        lofo[f"{m:g}"] = {"rows": int(test.sum()),
                          **_scores(Y[test], _predict(fit(X[~test], Y[~test], **fit_args), X[test]))}
    order = np.random.default_rng(fit_args.get("seed", 0)).permutation(len(X))
    P = np.zeros_like(Y)
    for k in range(folds):
        test = order[k::folds]
        train = np.setdiff1d(order, test)
        P[test] = _predict(fit(X[train], Y[train], **fit_args), X[test])
    pooled = {}
    for j, w in enumerate(WEIGHTS):
        rm = [v[w]["rmse_log"] for v in lofo.values()]
        pooled[w] = {"rmse_log_mean": float(np.mean(rm)) if rm else None}
    return {"leave_one_friction_out": lofo, "leave_one_friction_out_mean": pooled,
            f"kfold_{folds}": _scores(Y, P), "constant_baseline": _scores(Y, np.broadcast_to(Y.mean(axis=0), Y.shape))}


def train(labels_dirs, out, trees: int = TREES, depth: int = DEPTH, learning_rate: float = LEARNING_RATE,
          include_invalid: bool = False, feature_set: str = "paper", seed: int = 0) -> PaIMLModel:
    """Train on ``labels_dirs``, validate, write the model to ``out`` and return it."""
    X, Y, mu, sources = load_rows(labels_dirs, feature_set, include_invalid)
    fit_args = {"trees": trees, "depth": depth, "learning_rate": learning_rate, "seed": seed}
    metrics = validate(X, Y, mu, **fit_args)
    sidecar = {"format": FORMAT, "feature_set": feature_set, "features": list(FEATURE_SETS[feature_set]),
               "target_transform": TRANSFORM, "weights": list(WEIGHTS), "box": default_box(),
               "feature_ranges": np.column_stack([X.min(axis=0), X.max(axis=0)]).tolist(),
               "xgboost_version": xgboost_version(), "training": {**fit_args, "include_invalid": include_invalid,
                                                                 "rows": len(X), "mu": sorted(set(mu.tolist()))},
               "labels": sources, "metrics": metrics, "code_version": code_version(), "machine": machine(),
               "created": now()}
    model = PaIMLModel(fit(X, Y, **fit_args), sidecar)
    model.save(out)
    return model


def format_metrics(sidecar: dict) -> str:
    """The validation table: RMSE in log q and R² per weight."""
    m = sidecar["metrics"]
    lines = [f"{sidecar['training']['rows']} labels, {sidecar['training']['trees']} trees of depth "
             f"{sidecar['training']['depth']}; RMSE of log q (R²)",
             f"{'held out':<22}" + "".join(f"{w:>18}" for w in WEIGHTS)]

    def row(name, scores):
        return f"{name:<22}" + "".join(f"{scores[w]['rmse_log']:>10.4f} ({scores[w]['r2']:5.2f})" for w in WEIGHTS)

    for mu, s in m["leave_one_friction_out"].items():
        lines.append(row(f"mu {mu} ({s['rows']} rows)", s))
    kfold = next(k for k in m if k.startswith("kfold_"))
    lines.append(row(kfold.replace("_", " ").replace("kfold", "k-fold, k ="), m[kfold]))
    lines.append(row("predict the mean", m["constant_baseline"]))
    return "\n".join(lines)
