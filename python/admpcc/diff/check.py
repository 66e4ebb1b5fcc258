"""The paper scenario for :mod:`admpcc.diff`, its finite-difference checks (``admpcc diff
check``) and a traced Algorithm 1 (``admpcc diff optimize``), SPEC §5 and §6."""

from __future__ import annotations

import numpy as np

from .._sim import Sim, SurfaceMap, Track
from ..defaults import Q0
from ..defaults import H as H_DEFAULT
from ..model import ReferencePath, eta_from_mu
from ..mpcc import MPCC, MPCCConfig
from ..smoothed import NewtonFailure, SingularKKT
from ..tracks import resolve_real_track
from .rollout import DiffMPCC

PAPER_TRACK = "Oschersleben"  # x 0.25, half width 4 m (SPEC §6)
# Relative steps of the finite differences. P_j is solved to |r| ~ 1e-6 where active soft rows
# put its rounding level (admpcc.smoothed): a difference of z carries that noise over the step,
# the truncation error grows as the step squared, and which dominates depends on the column (the
# noise on q_c's, whose dz is small: 2.6e-3, 9.4e-4, 2.8e-4, 8.6e-5, 2.0e-5 at steps 1e-4 ..
# 1e-2 at one paper-track state; the truncation on q_l's: 1e-6 at 1e-3, 1e-4 at 1e-2). So dz/dq
# is compared with each of FD_STEPS and a column's error is its smallest. l(q) is only piecewise
# smooth (a stage of 100 may change branch), so its difference uses 1e-4 and is trusted only
# where the one with 1e-3 agrees with it to 1e-3 (FD_AGREE).
FD_STEPS = (1e-3, 3e-3, 1e-2)
FD_STEP_LOSS = 1e-4
FD_AGREE = 1e-3


class NotSmooth(RuntimeError):
    """``l(q)``'s finite differences with two steps disagree: no reference for its gradient."""


def paper_track(track_path=None) -> Track:
    """Oschersleben x 0.25 (SPEC §6): the CSV ``track_path``, else :func:`admpcc.tracks.resolve_real_track`'s
    (``ADMPCC_TRACK_PATH``, else the ``shared/tracks`` folder beside a source checkout)."""
    return Track.from_csv(track_path or resolve_real_track(PAPER_TRACK), scale=0.25)


def paper_setup(track_path=None, mpcc_config=None):
    """``(track, DiffMPCC)`` on :func:`paper_track` with a 4 m half width (SPEC §6)."""

    track = paper_track(track_path)
    ref = ReferencePath.from_export(track.export(), half_width=4.0)
    return track, DiffMPCC(MPCC(ref, mpcc_config or MPCCConfig()), track)


def lap_states(diff: DiffMPCC, mu: float, n: int, steps: int = 1200, vx0: float = 10.0):
    """``n`` states ``(x, theta)`` evenly spread over ``steps`` periods (a lap is about 1300) of
    the plain MPCC with ``eta(mu)`` driving the Rust plant on ``eta(mu)`` from ``theta = 0``."""

    eta, track = eta_from_mu(mu), diff.track
    sim = Sim(track, SurfaceMap(mu), x0=track.start_state(0.0, vx0), theta0=0.0, half_width=4.0)
    sim.set_eta(eta)
    x, theta = sim.state, sim.theta
    diff.mpcc.reset(x, theta)
    keep = set(np.linspace(steps // (2 * n), steps - 1, n).astype(int))
    states = []
    for k in range(steps):
        if k in keep:
            states.append((x.copy(), theta))
        info = sim.step(diff.mpcc.solve(x, theta, eta=eta).u0)
        if info["crashed"]:
            raise RuntimeError(f"the MPCC crashed at {info['progress']:.0f} m (mu {mu})")
        x, theta = info["state"], info["theta"]
    return states


def _rel(a, b) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def _check_state(diff: DiffMPCC, x, theta, eta, H: int) -> dict:
    """Both finite-difference checks at one state (see :func:`check`)."""
    q, tight = np.array(Q0), {"tol": 1e-10}
    diff.mpcc.reset(x, theta)
    diff.mpcc.solve(x, theta, q, eta)
    centre = diff.mpcc.plan_vector()
    start = dict(zip(("lam", "dual"), diff.smoothed.multipliers(*diff.mpcc.plan_multipliers())))
    sol = diff.smoothed.solve(x, theta, q, eta, centre, **start, **tight)
    sens = 0.0
    for j in range(3):
        errs = []
        for step in FD_STEPS:
            h = step * q[j]
            zs = [diff.smoothed.solve(x, theta, q + s * h * np.eye(3)[j], eta, centre, start=sol.z,
                                      lam=sol.lam, beta=sol.beta, sensitivities=False, **tight).z
                  for s in (1, -1)]
            errs.append(_rel(sol.dz[:, j], (zs[0] - zs[1]) / (2 * h)))
        sens = max(sens, min(errs))
    first = diff.rollout(x, theta, eta, q, H, **tight)
    again = dict(centres=first.solutions, predict=first, **tight)
    total = diff.rollout(x, theta, eta, q, H, **again)
    trunc = diff.rollout(x, theta, eta, q, H, truncated=True, **again)
    fds = np.zeros((2, 3))
    for k, step in enumerate((FD_STEP_LOSS, FD_STEPS[0])):
        for j in range(3):
            h = step * q[j]
            loss = [diff.rollout(x, theta, eta, q + s * h * np.eye(3)[j], H, gradient=False,
                                 **again).loss for s in (1, -1)]
            fds[k, j] = (loss[0] - loss[1]) / (2 * h)
    fd = fds[0]
    if _rel(fds[1], fd) > FD_AGREE:
        raise NotSmooth(f"l(q) not smooth at the difference scale: steps {FD_STEP_LOSS:g} and "
                        f"{FD_STEPS[0]:g} differ by {_rel(fds[1], fd):.1e} (gradient error against "
                        f"them {_rel(total.grad, fd):.1e}, {_rel(total.grad, fds[1]):.1e})")
    return {"theta": float(theta), "vx": float(x[3]), "sensitivity_rel_err": sens,
            "closed_loop_rel_err": _rel(total.grad, fd), "truncated_rel_err": _rel(trunc.grad, fd),
            "grad": total.grad.tolist(), "fd": fd.tolist(), "truncated": trunc.grad.tolist()}


def check(json: bool = False, mus=(0.8, 1.2), n_states: int = 5, H: int = H_DEFAULT,
          track_path=None) -> dict:
    """Finite-difference checks at ``n_states`` states per friction along a lap (SPEC §5).

    (a) ``dz/dq`` of one ``P_j`` solve (at the MPCC's solution as centre) against central
    differences of its solution, ``h = step q`` for each step of ``FD_STEPS`` (relative error:
    largest deviation over the largest FD entry, per column of ``q`` the smallest over the
    steps); (b) the closed loop's total ``dl/dq`` (centres: the first rollout's ``P_j``
    solutions, held fixed) against central differences of ``l``,
    ``h = FD_STEP_LOSS q`` (see ``FD_AGREE``); the truncated form's error beside it. The states
    are the first ``n_states`` of ``2 n_states`` spread over a lap where every ``P_j`` solve
    succeeds and ``l(q)`` is smooth at the difference scale; the others are listed under
    ``failed`` with the reason. ``json`` only selects the caller's
    output format; the result is the same dict either way.
    """

    _, diff = paper_setup(track_path)
    out = {"sensitivity_max_rel_err": 0.0, "closed_loop_max_rel_err": 0.0,
           "truncated_max_rel_err": 0.0, "states": 0, "H": H, "cases": [], "failed": []}
    for mu in mus:
        done = 0
        for x, theta in lap_states(diff, mu, 2 * n_states):
            if done == n_states:
                break
            try:
                case = {"mu": mu, **_check_state(diff, x, theta, eta_from_mu(mu), H)}
            except (NewtonFailure, SingularKKT, NotSmooth) as e:
                out["failed"].append({"mu": mu, "theta": float(theta), "reason": str(e)})
                continue
            done += 1
            out["cases"].append(case)
            for key in ("sensitivity", "closed_loop", "truncated"):
                out[f"{key}_max_rel_err"] = max(out[f"{key}_max_rel_err"], case[f"{key}_rel_err"])
    out["states"] = len(out["cases"])
    out["passed"] = (out["sensitivity_max_rel_err"] <= 1e-4 and out["closed_loop_max_rel_err"] <= 1e-3
                     and out["states"] == n_states * len(mus))
    return out


def format_check(result: dict) -> str:
    """The check as a table, one row per state."""
    lines = [f"{'mu':>4} {'theta m':>8} {'vx m/s':>7} {'dz/dq err':>10} {'dl/dq err':>10} {'truncated':>10}"]
    for c in result["cases"]:
        lines.append(f"{c['mu']:4.1f} {c['theta']:8.1f} {c['vx']:7.2f} {c['sensitivity_rel_err']:10.1e} "
                     f"{c['closed_loop_rel_err']:10.1e} {c['truncated_rel_err']:10.1e}")
    lines.append(f"max: dz/dq {result['sensitivity_max_rel_err']:.1e} (<= 1e-4), dl/dq "
                 f"{result['closed_loop_max_rel_err']:.1e} (<= 1e-3), truncated "
                 f"{result['truncated_max_rel_err']:.1e}; {result['states']} states, H = {result['H']}: "
                 + ("passed" if result["passed"] else "FAILED"))
    for f in result["failed"]:
        lines.append(f"skipped mu {f['mu']:.1f}, theta {f['theta']:.1f} m: {f['reason']}")
    return "\n".join(lines)


def optimize_at(mu: float = 1.2, theta: float = 100.0, H: int = H_DEFAULT, n_iter: int = 10,
                q0=Q0, track_path=None) -> dict:
    """Algorithm 1 at the state where the plain MPCC, driving the paper scenario at ``mu`` from
    ``theta = 0``, first reaches progress ``theta``; the trace as a dict. Raises ValueError for
    a value out of range (``theta``: on the lap, ``[0, its length)``)."""

    if not 0.0 < mu <= 2.0 or H < 1 or n_iter < 1:
        raise ValueError(f"--mu must be in (0, 2], --H and --iters >= 1, got {mu}, {H} and {n_iter}")
    length = paper_track(track_path).length  # before the MPCC is built
    if not 0.0 <= theta < length:
        raise ValueError(f"--theta must be in [0, {length:.1f}) m, the lap of {PAPER_TRACK} x 0.25, got {theta}")
    _, diff = paper_setup(track_path)
    steps = int(theta / (2.0 * diff.dt)) + 1  # an upper bound: the car runs faster than 2 m/s
    for x, th in lap_states(diff, mu, steps, steps=steps):
        if th >= theta:
            break
    res = diff.optimize(x, th, eta_from_mu(mu), q0=q0, H=H, n_iter=n_iter)
    return {"mu": mu, "theta": float(th), "vx": float(x[3]), "H": H, "q": res.q.tolist(),
            "loss": res.loss, "q_iter": [list(map(float, q)) for q in res.q_iter],
            "loss_iter": [float(v) for v in res.loss_iter], "accepted": [bool(a) for a in res.accepted],
            "seconds": res.seconds, "solve_s": res.solve_s, "sensitivity_s": res.sensitivity_s}


def format_optimization(result: dict) -> str:
    """Algorithm 1's trace as a table."""
    lines = [f"mu {result['mu']}, theta {result['theta']:.1f} m, vx {result['vx']:.2f} m/s, "
             f"H = {result['H']}", f"{'j':>2} {'q_c':>9} {'q_l':>9} {'q_v':>9} {'l':>12}  accepted"]
    for j, (q, l, ok) in enumerate(zip(result["q_iter"], result["loss_iter"], result["accepted"])):
        lines.append(f"{j:2d} {q[0]:9.4g} {q[1]:9.4g} {q[2]:9.4g} {l:12.1f}  {'yes' if ok else 'no'}")
    lines.append(f"q = {', '.join(f'{v:.4g}' for v in result['q'])}, l = {result['loss']:.1f}; "
                 f"{result['seconds']:.1f} s (NLP solves {result['solve_s']:.1f} s, sensitivities "
                 f"{result['sensitivity_s']:.1f} s)")
    return "\n".join(lines)
