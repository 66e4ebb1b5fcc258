"""``admpcc paiml train``: one XGBoost regressor of ``log q`` per weight, from label sets.

Training rows: the labels with ``status == "ok"`` and, unless ``include_invalid``, ``valid``
(the label's ``q`` neither crashed the real closed loop nor lost progress against ``Q0``,
:mod:`admpcc.labels.task`). Targets: ``log q`` (the weights span orders of magnitude and
Algorithm 1 moves them multiplicatively). Validation, stored in the sidecar and printed:
leave-one-friction-out (train on every other ``mu``, test on this one), with label sets of several
tracks leave-one-track-out (the same per track), and 5-fold (seeded), RMSE in ``log q`` and R² per
weight. Features: the set a model names (:mod:`admpcc.paiml.features`), computed from each label's
state on its label set's track by the same function the controllers call online.
"""

from __future__ import annotations

import numpy as np
import xgboost

from .._sim import Track
from ..defaults import DEPTH, LEARNING_RATE, TREES
from ..labels.settings import LabelError
from ..labels.store import LabelStore
from ..model import ETA_NAMES, STATE_NAMES, ReferencePath
from ..mpcc.identity import UNRECORDED
from ..paiml.features import FEATURE_SETS, PAPER_FEATURES, TRACK_BOUND, feature_function, track_identity
from ..paiml.model import FORMAT, TRANSFORM, WEIGHTS, PaIMLModel, default_box, xgboost_version
from ..provenance import code_version, machine, now, stable_hash
from ..tracks import resolve_track


def _track_ref(scenario: dict):
    """The centre line (:class:`admpcc.model.ReferencePath`) of a label set's states scenario."""

    track = Track.from_csv(resolve_track(scenario["track"]), scale=scenario["scale"])
    return ReferencePath.from_export(track.export(), half_width=scenario.get("half_width"))


def row_features(rows: list[dict], feature_set: str, scenario: dict) -> list[list[float]]:
    """The ``feature_set`` features of label rows of the states ``scenario``: the paper's as the
    labels stored them, others by their online function on the rows' state, ``theta`` and ``eta``."""

    if feature_set == "paper":
        return [[r[f"f_{n}"] for n in PAPER_FEATURES] for r in rows]
    f = feature_function(feature_set, _track_ref(scenario))
    return [f(np.array([r[n] for n in STATE_NAMES]), r["theta"], np.array([r[f"eta_{n}"] for n in ETA_NAMES])).tolist()
            for r in rows]


def load_rows(labels_dirs, feature_set: str = "paper", include_invalid: bool = False):
    """``(X, log Q, mu, track, sources)`` of the usable rows of the label sets in ``labels_dirs``
    (``track``: each row's track name)."""

    if feature_set not in FEATURE_SETS:
        raise ValueError(f"unknown feature set {feature_set!r} (known: {', '.join(FEATURE_SETS)})")
    xs, ys, mus, tracks, sources = [], [], [], [], []
    for folder in labels_dirs:
        store = LabelStore(folder)
        manifest, table = store.manifest(), store.table()
        if manifest is None or table is None:
            raise LabelError(f"{folder}: no label set here")
        scenario = manifest["states"]["scenario"]
        rows = [r for r in table.to_pylist() if r["status"] == "ok" and (include_invalid or r["valid"])]
        xs += row_features(rows, feature_set, scenario)
        ys += [[np.log(r[w]) for w in WEIGHTS] for r in rows]
        mus += [r["mu"] for r in rows]
        tracks += [scenario["track"]] * len(rows)
        sources.append({"path": str(folder), "manifest_hash": stable_hash(manifest),
                        "settings_hash": manifest["settings_hash"], "rows": table.num_rows, "rows_used": len(rows),
                        "track": scenario["track"], "scale": scenario["scale"],
                        "mpcc_identity": manifest.get("mpcc_identity", UNRECORDED), "mpcc": manifest.get("mpcc")})
    if len(xs) < 10:
        raise LabelError(f"only {len(xs)} usable labels in {', '.join(map(str, labels_dirs))}: need 10 at least")
    return np.array(xs), np.array(ys), np.array(mus), np.array(tracks), sources


def fit(X, Y, trees: int = TREES, depth: int = DEPTH, learning_rate: float = LEARNING_RATE, seed: int = 0):
    """One booster per column of ``Y``."""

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
    d = xgboost.DMatrix(X)
    return np.column_stack([b.predict(d) for b in boosters])


def _held_out(X, Y, groups, **fit_args) -> dict:
    """Scores on each group of rows of a model trained on the others."""
    out = {}
    for g in sorted(set(groups)):
        test = groups == g
        if test.all():
            continue
        out[f"{g:g}" if isinstance(g, float) else str(g)] = {
            "rows": int(test.sum()), **_scores(Y[test], _predict(fit(X[~test], Y[~test], **fit_args), X[test]))}
    return out


def validate(X, Y, mu, folds: int = 5, tracks=None, **fit_args) -> dict:
    """Leave-one-friction-out, leave-one-track-out (with rows of several ``tracks``) and
    ``folds``-fold scores (module docstring)."""
    lofo = _held_out(X, Y, np.round(np.asarray(mu, dtype=float), 6), **fit_args)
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
    out = {"leave_one_friction_out": lofo, "leave_one_friction_out_mean": pooled,
           f"kfold_{folds}": _scores(Y, P), "constant_baseline": _scores(Y, np.broadcast_to(Y.mean(axis=0), Y.shape))}
    if tracks is not None and len(set(tracks)) > 1:
        out["leave_one_track_out"] = _held_out(X, Y, np.asarray(tracks), **fit_args)
    return out


def train(labels_dirs, out, trees: int = TREES, depth: int = DEPTH, learning_rate: float = LEARNING_RATE,
          include_invalid: bool = False, feature_set: str = "paper", seed: int = 0) -> PaIMLModel:
    """Train on ``labels_dirs``, validate, write the model to ``out`` and return it."""
    if trees < 1 or depth < 1 or not 0.0 < learning_rate <= 1.0 or seed < 0:
        raise ValueError(f"--trees and --depth must be >= 1, --learning-rate in (0, 1], --seed >= 0, got {trees}, "
                         f"{depth}, {learning_rate} and {seed}")
    X, Y, mu, tracks, sources = load_rows(labels_dirs, feature_set, include_invalid)
    bound = _training_track(sources, feature_set) if feature_set in TRACK_BOUND else None
    mpcc = _one_mpcc(sources)
    fit_args = {"trees": trees, "depth": depth, "learning_rate": learning_rate, "seed": seed}
    metrics = validate(X, Y, mu, tracks=tracks, **fit_args)
    sidecar = {"format": FORMAT, "feature_set": feature_set, "features": list(FEATURE_SETS[feature_set]),
               "target_transform": TRANSFORM, "weights": list(WEIGHTS), "box": default_box(),
               "feature_ranges": np.column_stack([X.min(axis=0), X.max(axis=0)]).tolist(),
               "xgboost_version": xgboost_version(), "training": {**fit_args, "include_invalid": include_invalid,
                                                                 "rows": len(X), "mu": sorted(set(mu.tolist()))},
               "labels": [{k: v for k, v in src.items() if k != "mpcc"} for src in sources], "mpcc": mpcc,
               "track": bound, "metrics": metrics, "code_version": code_version(),
               "machine": machine(), "created": now()}
    model = PaIMLModel(fit(X, Y, **fit_args), sidecar)
    model.save(out)
    return model


def _one_mpcc(sources: list[dict]) -> dict:
    """The one MPCC (``identity`` and ``settings``, as the model's sidecar records it) of the label
    sets of ``sources``; :class:`LabelError` where they are of several: their ``q`` answer
    different problems, and a model of the mixture would answer none of them."""
    found = {s["mpcc_identity"] for s in sources}
    if len(found) > 1:
        sets = "; ".join(f"{s['path']}: {s['mpcc_identity']}" for s in sources)
        raise LabelError(f"these label sets are of different MPCCs ({sets}): train on the sets of one MPCC, or "
                         "label the others' states again with this code (`admpcc labels generate STATES --out NEW`)")
    return {"identity": sources[0]["mpcc_identity"], "settings": sources[0]["mpcc"]}


def _training_track(sources: list[dict], feature_set: str) -> dict:
    """The one track of label sets for a :data:`TRACK_BOUND` feature set, with its identity."""
    found = {(s["track"], s["scale"]) for s in sources}
    if len(found) > 1:
        names = ", ".join(f"{t} x {sc:g}" for t, sc in sorted(found))
        raise ValueError(f"the {feature_set!r} features include theta, which means another place on each track, "
                         f"and these label sets are of {names}: train on one track's labels, or use the "
                         f"road-ahead features (--features preview) for a model of several")
    (name, scale), = found
    return {"name": name, "scale": scale, **track_identity(_track_ref({"track": name, "scale": scale}))}


def format_metrics(sidecar: dict) -> str:
    """The validation table: RMSE in log q and R² per weight."""
    m = sidecar["metrics"]
    lines = [f"{sidecar['training']['rows']} labels, {sidecar['training']['trees']} trees of depth "
             f"{sidecar['training']['depth']}; RMSE of log q (R²)",
             f"{'held out':<26}" + "".join(f"{w:>18}" for w in WEIGHTS)]

    def row(name, scores):
        return f"{name:<26}" + "".join(f"{scores[w]['rmse_log']:>10.4f} ({scores[w]['r2']:5.2f})" for w in WEIGHTS)

    for mu, s in m["leave_one_friction_out"].items():
        lines.append(row(f"mu {mu} ({s['rows']} rows)", s))
    for track, s in m.get("leave_one_track_out", {}).items():
        lines.append(row(f"{track} ({s['rows']} rows)", s))
    kfold = next(k for k in m if k.startswith("kfold_"))
    lines.append(row(kfold.replace("_", " ").replace("kfold", "k-fold, k ="), m[kfold]))
    lines.append(row("predict the mean", m["constant_baseline"]))
    return "\n".join(lines)
