"""Time per PaIML label: Algorithm 1 (H = 100, 10 rollouts) at a few states of a lap.

The states come from the plain MPCC driving Oschersleben x 0.25 on the Rust plant at
``mu = 1.2`` (not timed); a state where the first rollout's ``P_j`` cannot be solved gives no
label and is listed under ``failed``. Per label: wall time, the share spent in NLP solves (the MPCC's
FATROP solves of the first rollout and every ``P_j`` Newton solve) and in sensitivities
(IFT and tangents of the accepted rollouts that another step follows, the plant's Jacobians and
the closed-loop propagation) of the rollouts that finished (the rest is rollouts abandoned when
a ``P_j`` solve failed), Newton iterations, fallback continuations, rollouts re-centred
at the MPCC's solutions from some stage on (:mod:`admpcc.diff.rollout`), rejected candidates, and
``l`` before and after; ``work``: what the Rust Newton iteration spent
(:attr:`admpcc._sim.PjNewton.work`: steps, those of failed attempts included, Hessian and
Jacobian evaluations, inertia corrections, and the seconds in the evaluations, in the KKT
factorisations and solves, and in all).

    run() -> {"seconds_per_label", "solve_fraction", "H", "iters", "labels": [...]}
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from ..defaults import H as H_DEFAULT
from ..diff.check import lap_states, paper_setup
from ..model import eta_from_mu
from ..smoothed import NewtonFailure, SingularKKT


def run(n_states: int = 4, H: int = H_DEFAULT, n_iter: int = 10, mu: float = 1.2,
        track_path=None) -> dict:
    _, diff = paper_setup(track_path)
    eta = eta_from_mu(mu)
    labels, failed = [], []
    newton = diff.smoothed.newton
    for x, theta in lap_states(diff, mu, n_states):
        before = newton.work
        try:
            res = diff.optimize(x, theta, eta, H=H, n_iter=n_iter)
        except (NewtonFailure, SingularKKT) as e:  # the first rollout: no label at this state
            failed.append({"theta": float(theta), "reason": str(e)})
            continue
        finite = [l for l in res.loss_iter if np.isfinite(l)]
        labels.append({"theta": float(theta), "vx": float(x[3]), "seconds": res.seconds,
                       "solve_s": res.solve_s, "sensitivity_s": res.sensitivity_s,
                       "newton_iterations": res.newton_iterations, "fallbacks": res.fallbacks,
                       "recentred": res.recentred,
                       "rejected": int(len(res.accepted) - sum(res.accepted)),
                       "loss_first": finite[0], "loss_best": res.loss, "q": res.q.tolist(),
                       "work": {k: v - before[k] for k, v in newton.work.items()}})
    total = sum(lab["seconds"] for lab in labels) or np.nan
    return {"seconds_per_label": total / max(len(labels), 1),
            "solve_fraction": sum(lab["solve_s"] for lab in labels) / total,
            "sensitivity_fraction": sum(lab["sensitivity_s"] for lab in labels) / total,
            "H": H, "iters": n_iter, "mu": mu, "labels": labels, "failed": failed}


def format_table(result: dict) -> str:
    lines = [f"{'theta m':>8} {'vx':>6} {'s/label':>8} {'solve s':>8} {'sens s':>7} {'Newton':>7} "
             f"{'steps':>6} {'eval s':>6} {'KKT s':>6} "
             f"{'fallbk':>6} {'recent':>6} {'reject':>6} {'l first':>10} {'l best':>10}  q"]
    for lab in result["labels"]:
        w = lab["work"]
        lines.append(f"{lab['theta']:8.1f} {lab['vx']:6.2f} {lab['seconds']:8.2f} {lab['solve_s']:8.2f} "
                     f"{lab['sensitivity_s']:7.2f} {lab['newton_iterations']:7d} {w['steps']:6d} "
                     f"{w['hessian_s'] + w['jacobian_s']:6.2f} {w['kkt_s']:6.2f} {lab['fallbacks']:6d} "
                     f"{lab['recentred']:6d} {lab['rejected']:6d} {lab['loss_first']:10.0f} "
                     f"{lab['loss_best']:10.0f}  "
                     + ", ".join(f"{v:.4g}" for v in lab["q"]))
    lines.append(f"{result['seconds_per_label']:.2f} s per label (H = {result['H']}, {result['iters']} "
                 f"rollouts, mu = {result['mu']}); NLP solves {100 * result['solve_fraction']:.0f} %, "
                 f"sensitivities {100 * result['sensitivity_fraction']:.0f} %")
    lines += [f"no label at theta {f['theta']:.1f} m: {f['reason']}" for f in result["failed"]]
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=4)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    result = run(n_states=args.states)
    result["wall_s"] = time.perf_counter() - started
    print(json.dumps(result, indent=2) if args.json else format_table(result))


if __name__ == "__main__":
    main()
