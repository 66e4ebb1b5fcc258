"""The MHE's identification cases on the Rust plant (``admpcc mhe check``, SPEC §4).

Limit corners at several ``mu`` (single-surface settings), a step of ``mu`` in a limit corner
(multi-surface settings), and a straight and a gentle corner on a slippery road, where the prior
must hold because the tyres work far below their peak. ``settings`` other than ``"paper"`` runs
every case with one of the two settings, to see what each gives up where the other is meant.
"""

from __future__ import annotations

import math

import numpy as np

from .. import _sim
from ..defaults import DT, ETA_GT, MHE_MULTI, MHE_NAMED, MHE_SINGLE
from ..model import effective_peak_friction, eta_from_mu, tyre_friction
from .mhe import MHE
from .settings import MHEConfig

IDENT_MUS = (0.6, 0.8, 1.0, 1.2)
IDENT_TOL, STEP_TOL, DRIFT_TOL = 0.05, 0.10, 0.02
IDENT_SETTLE_S, STEP_SETTLE_S = 2.0, 1.0
GENTLE_AY_G = 0.2
_V_REF = 15.0


def open_ground():
    """A circle of 1 km radius and unbounded width: the plant's track plays no part in the check."""
    s = np.linspace(0.0, 2.0 * np.pi, 400, endpoint=False)
    return _sim.Track.from_arrays(1e3 * np.cos(s), 1e3 * np.sin(s), np.full(400, 5.0), np.full(400, 5.0))


def drive(mu_of_t, ay_of_t, mhe: MHE, t_end: float, accel_of_t=None, dt: float = DT):
    """Closed-loop manoeuvre on the Rust plant (10 sub-steps) with the truth ``eta(mu_of_t(t))``.

    The driver holds ``vx`` at 15 m/s (or follows ``accel_of_t``, m/s^2) and steers at a rate
    proportional to the yaw-rate error towards ``ay_of_t(t) / vx``: a limit corner when the target
    exceeds what the road gives, a gentle one when it is small. Returns per period ``t``, the
    estimate's effective ``mu``, the true ``mu`` and the tyre utilisation per axle (``mu_f / D``,
    ``mu_r / D`` of the truth) as an (n, 5) array.
    """
    p = mhe.params
    track = open_ground()
    sim = _sim.Sim(track, None, x0=track.start_state(0.0, _V_REF), theta0=0.0, params=p, dt=dt,
                   half_width=1e9)
    x, u_prev, rows = sim.state, np.zeros(2), []
    mhe.reset()
    for k in range(int(round(t_end / dt)) + 1):
        t = k * dt
        mu = mu_of_t(t)
        eta_true = eta_from_mu(mu)
        sim.set_eta(eta_true)
        mhe.update(x, u_prev)
        mu_f, mu_r = tyre_friction(x, eta_true, p)
        rows.append((t, mhe.effective_mu, mu, abs(mu_f) / mu, abs(mu_r) / mu))
        ddelta = 1.0 * (ay_of_t(t) / max(x[3], 1.0) - x[5])
        accel = 2.0 * (_V_REF - x[3]) if accel_of_t is None else accel_of_t(t)
        info = sim.step([ddelta, p.m * accel + p.Cr0 + p.Cr2 * x[3] ** 2])
        x, u_prev = info["state"], info["applied"]
    return np.array(rows)


def _settle_time(rows, tol: float, t_from: float = 0.0) -> float:
    """First time (s after ``t_from``) from which the estimate stays within ``tol`` of the truth."""
    bad = np.abs(rows[:, 1] / rows[:, 2] - 1.0) > tol
    late = rows[:, 0] >= t_from - 1e-9
    idx = np.nonzero(bad & late)[0]
    if idx.size and idx[-1] == len(rows) - 1:
        return math.inf
    start = rows[idx[-1] + 1, 0] if idx.size else t_from
    return float(start - t_from)


def ramp_ay(a_g: float, t_ramp: float = 0.5):
    """A lateral-acceleration target (m/s^2 of t) rising to ``a_g`` g over ``t_ramp`` s."""
    return lambda t: a_g * 9.81 * min(t / t_ramp, 1.0)


def check(json: bool = False, prior: str = "paper", settings: str = "paper") -> dict:
    """Runs the identification cases of SPEC §4 on the Rust plant with the MHE's ``prior``
    centre (:data:`admpcc.defaults.MHE_PRIORS`); see the module docstring. ``settings``:
    ``"paper"`` (each case with SPEC §4's settings for it) or a key of :data:`admpcc.defaults.MHE_NAMED`
    (every case with those).

    Returns the headline numbers, ``passed`` and one entry per case. With ``json`` a settle time
    that never came (``inf``) is written as ``None``, so the result is strict JSON.
    """
    if settings != "paper" and settings not in MHE_NAMED:
        raise ValueError(f"settings must be 'paper' or one of {', '.join(MHE_NAMED)}, got {settings!r}")
    # The limit corners' and the step's settings: SPEC §4's for each, or the chosen ones for both.
    ident, step = (MHE_SINGLE, MHE_MULTI) if settings == "paper" else (MHE_NAMED[settings],) * 2
    cases = []
    for mu in IDENT_MUS:
        rows = drive(lambda t, mu=mu: mu, ramp_ay(0.9 * mu), MHE(MHEConfig(**ident, prior=prior)), t_end=4.0)
        settle = _settle_time(rows, IDENT_TOL)
        err = float(np.max(np.abs(rows[rows[:, 0] >= IDENT_SETTLE_S, 1] / mu - 1.0)))
        util = float(np.min(np.max(rows[:, 3:5], axis=0)))
        cases.append({"name": f"limit corner, mu={mu}", "kind": "ident", "mu_true": mu,
                      "settings": dict(ident), "min_axle_peak_utilisation": util,
                      "settle_s": settle, "max_rel_err": err,
                      "pass": settle <= IDENT_SETTLE_S and util > 0.8 and err <= IDENT_TOL})
    t_step = 3.0
    rows = drive(lambda t: 1.2 if t < t_step else 0.7, ramp_ay(0.9 * 1.2), MHE(MHEConfig(**step, prior=prior)), t_end=5.0)
    settle = _settle_time(rows, STEP_TOL, t_from=t_step)
    util = float(np.min(np.max(rows[(rows[:, 0] > 1.0) & (rows[:, 0] < t_step), 3:5], axis=0)))
    err = float(np.max(np.abs(rows[rows[:, 0] >= t_step + STEP_SETTLE_S, 1] / 0.7 - 1.0)))
    cases.append({"name": "mu step 1.2 -> 0.7 in a limit corner", "kind": "step", "mu_true": 0.7,
                  "settings": dict(step), "min_axle_peak_utilisation": util, "settle_s": settle,
                  "max_rel_err": err, "pass": settle <= STEP_SETTLE_S and util > 0.8})
    prior_mu = effective_peak_friction(ETA_GT)[2]
    # A straight is driven with lane-keeping corrections (+-0.05 g) while accelerating and braking.
    surge = lambda t: 2.0 if (t // 1.0) % 2 == 0 else -2.0  # noqa: E731
    weave = lambda t: 0.05 * 9.81 * math.sin(2.0 * math.pi * t / 1.5)  # noqa: E731
    pairs = (("single", MHE_SINGLE), ("multi", MHE_MULTI)) if settings == "paper" else ((settings, ident),)
    for label, chosen in pairs:
        for name, ay, accel in (("straight", weave, surge),
                                (f"gentle corner {GENTLE_AY_G} g", ramp_ay(GENTLE_AY_G), None)):
            rows = drive(lambda t: 0.7, ay, MHE(MHEConfig(**chosen, prior=prior)), t_end=4.0, accel_of_t=accel)
            drift = float(np.max(np.abs(rows[:, 1] / prior_mu - 1.0)))
            cases.append({"name": f"{name}, mu=0.7, {label}-surface settings", "kind": "drift",
                          "mu_true": 0.7, "settings": dict(chosen),
                          "max_axle_peak_utilisation": float(np.max(rows[:, 3:5])),
                          "max_drift": drift, "pass": drift <= DRIFT_TOL})
    if json:
        for c in cases:
            if "settle_s" in c and not math.isfinite(c["settle_s"]):
                c["settle_s"] = None
    return {
        "ident_max_rel_err": max(c["max_rel_err"] for c in cases if c["kind"] == "ident"),
        "step_settle_s": next(c["settle_s"] for c in cases if c["kind"] == "step"),
        "straight_max_drift": max(c["max_drift"] for c in cases if c["kind"] == "drift"),
        "passed": all(c["pass"] for c in cases),
        "cases": cases,
    }


def format_check(result: dict) -> str:
    """The table of ``admpcc mhe check``."""
    def num(v, fmt):
        return "never" if v is None or not math.isfinite(v) else fmt.format(v)

    lines = [f"{'case':<52} {'T,c,sigma':<12} {'util':>5} {'settle':>7} {'error':>7}  result"]
    for c in result["cases"]:
        s = c["settings"]
        err = c.get("max_rel_err", c.get("max_drift"))
        settle = num(c["settle_s"], "{:.2f} s") if "settle_s" in c else "-"
        util = c.get("min_axle_peak_utilisation", c.get("max_axle_peak_utilisation"))
        setting = f"{s['T']},{s['c']},{s['sigma']}"
        lines.append(f"{c['name']:<52} {setting:<12} {util:5.2f} {settle:>7} "
                     f"{100 * err:6.2f}%  {'pass' if c['pass'] else 'FAIL'}")
    lines.append(f"identification error <= {100 * IDENT_TOL:.0f}% after {IDENT_SETTLE_S:.0f} s: "
                 f"max {100 * result['ident_max_rel_err']:.2f}%; step settles (<= {100 * STEP_TOL:.0f}%) "
                 f"in {num(result['step_settle_s'], '{:.2f} s')}; drift from the prior "
                 f"<= {100 * DRIFT_TOL:.0f}%: max {100 * result['straight_max_drift']:.2f}%")
    lines.append("PASSED" if result["passed"] else "FAILED")
    return "\n".join(lines)
