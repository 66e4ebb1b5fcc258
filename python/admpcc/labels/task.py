"""One label: Algorithm 1 at one state, then its validation on the real closed loop.

Runs in any process (the caller's, or a Dask worker's): :func:`label` builds the MPCC and its
smoothed problem once per process and problem (``_SOLVERS``), so a worker loads the compiled
library once, not per task. A label depends only on its state, the problem and the settings.

Validation (``settings.validate``): the label's ``q`` and ``Q0`` each drive the real MPCC (the
settings' solver, the true ``eta(mu)``) on the Rust plant from the label's state for ``2 H``
steps; the columns give the progress after ``H`` and ``2 H`` steps, where the car crashed (if
it did) and the solver failures. A label is ``valid`` when its ``q`` neither crashes nor loses
more than ``PROGRESS_TOL`` of ``Q0``'s progress over ``2 H`` steps.
"""

from __future__ import annotations

import time

import numpy as np

from .._sim import Sim, SurfaceMap, Track
from ..defaults import Q0
from ..diff import DiffMPCC
from ..model import ETA_NAMES, STATE_NAMES, ReferencePath, eta_from_mu
from ..mpcc import MPCC, MPCCConfig
from ..paiml.features import PAPER_FEATURES, paper_features
from ..provenance import stable_hash
from ..settings import from_dict
from ..smoothed import NewtonFailure, SingularKKT
from .schema import Q_NAMES, complete_row

PROGRESS_TOL = 0.01
"""Share of ``Q0``'s progress over ``2 H`` steps that a valid label's ``q`` may lose."""

_SOLVERS: dict[str, object] = {}


def _diff_mpcc(problem: dict, settings: dict):
    """The :class:`admpcc.diff.DiffMPCC` of ``problem``, built once per process."""
    key = stable_hash(problem)
    if key not in _SOLVERS:
        pts = problem["points"]
        track = Track.from_arrays(pts["x"], pts["y"], pts["w_right"], pts["w_left"], scale=problem["scale"])
        ref = ReferencePath.from_export(track.export(), half_width=problem["half_width"])
        config = from_dict(MPCCConfig, problem["mpcc"])
        _SOLVERS.clear()  # one problem per worker at a time
        _SOLVERS[key] = DiffMPCC(MPCC(ref, config), track)
    return _SOLVERS[key]


def _drive(diff, problem: dict, x, theta: float, mu: float, q, steps: int) -> dict:
    """The real MPCC at weights ``q`` on the plant from ``(x, theta)`` for ``steps`` steps."""
    eta, track = eta_from_mu(mu), diff.track
    sim = Sim(track, SurfaceMap(mu), x0=x, theta0=theta, dt=problem["dt"], half_width=problem["half_width"])
    mpcc = diff.mpcc
    mpcc.reset(x, theta)
    obs_x, obs_theta, half, crash = x, theta, None, None
    for k in range(steps):
        info = sim.step(mpcc.solve(obs_x, obs_theta, q, eta).u0)
        if k + 1 == steps // 2:
            half = float(info["progress"])
        if info["crashed"]:
            crash = (k + 1, float(info["theta"]))
            break
        obs_x, obs_theta = info["state"], info["theta"]
    return {"progress_H": half if half is not None else float(sim.progress), "progress_2H": float(sim.progress),
            "crash_step": None if crash is None else crash[0], "crash_theta": None if crash is None else crash[1],
            "failures": int(mpcc.failures)}


def _validation(diff, problem, settings, x, theta, mu, q) -> dict:
    out, steps = {}, 2 * settings["H"]
    for name, weights in (("q", q), ("q0", Q0)):
        if weights is None:
            res = {"progress_H": None, "progress_2H": None, "crash_step": None, "crash_theta": None, "failures": None}
        else:
            res = _drive(diff, problem, x, theta, mu, np.asarray(weights, dtype=float), steps)
        out.update({f"val_{name}_{k}": v for k, v in res.items()})
    if q is None:
        out["val_gain"], out["valid"] = None, False
    else:
        base = out["val_q0_progress_2H"]
        out["val_gain"] = out["val_q_progress_2H"] / base - 1.0 if base > 0 else None
        out["valid"] = out["val_q_crash_step"] is None and (out["val_gain"] is None or out["val_gain"] >= -PROGRESS_TOL)
    return out


def label(state: dict, problem: dict, settings: dict, settings_hash: str) -> dict:
    """The row of one label (the module docstring); never raises for a numerical failure:
    the row's ``status`` is ``failed`` and ``reason`` says why."""
    started = time.perf_counter()
    mu, theta = float(state["mu"]), float(state["theta"])
    x = np.array([state[n] for n in STATE_NAMES], dtype=float)
    eta = np.array([state[f"eta_{n}"] for n in ETA_NAMES], dtype=float)
    row = {"id": state["id"], "mu": mu, "theta": theta, "lap_frac": state.get("lap_frac"),
           **dict(zip(STATE_NAMES, x.tolist())), **{f"eta_{n}": float(v) for n, v in zip(ETA_NAMES, eta)},
           **{f"f_{n}": float(v) for n, v in zip(PAPER_FEATURES, paper_features(x, theta, eta))},
           **{f"q0_{n}": float(v) for n, v in zip(Q_NAMES, Q0)}}
    diff = _diff_mpcc(problem, settings)
    q = None
    try:
        res = diff.optimize(x, theta, eta, q0=Q0, H=settings["H"], n_iter=settings["iters"],
                            gamma0=settings["gamma0"], tol=settings["tol"])
        finite = [v for v in res.loss_iter if np.isfinite(v)]
        q = res.q
        row.update({**{f"q_{n}": float(v) for n, v in zip(Q_NAMES, q)}, "l_first": float(finite[0]),
                    "l_best": float(res.loss), "accepted": int(sum(res.accepted)) - 1,
                    "rejected": int(len(res.accepted) - sum(res.accepted)),
                    "newton_steps": int(res.newton_iterations), "fallbacks": int(res.fallbacks),
                    "recentred": int(res.recentred), "status": "ok", "reason": ""})
    except (NewtonFailure, SingularKKT, FloatingPointError, ValueError, np.linalg.LinAlgError) as e:
        row.update({"status": "failed", "reason": f"{type(e).__name__}: {e}"[:300]})
    if settings["validate"]:
        row.update(_validation(diff, problem, settings, x, theta, mu, q))
    row.update({"seconds": time.perf_counter() - started, "settings_hash": settings_hash})
    return complete_row(row)
