"""Why a race ended in a crash, in one sentence computed from the recorded steps.

A crash is the car's centre of mass beyond the half width (SPEC §2). The explanation looks at the
last :data:`WINDOW_S` seconds before it and at the centre line from where the car was then to
:data:`LOOKAHEAD_M` metres past the crash point, and reports:

* where: the progress of the crash (and the lap, after the first), the edge (left or right of the
  direction of travel) and whether that is the outside or the inside of the corner;
* the tightest corner of that stretch (centre-line radius ``1 / |kappa|``, from the track's
  spline), or that it was a straight (no radius under :data:`STRAIGHT_RADIUS_M`);
* the speed ``vx`` at the corner's entry (the first point before its apex where the curvature
  reaches half the apex's), or at the crash if the car never got there, against the braking
  viability envelope the MPCC's speed rows use at the same point
  (:class:`admpcc.model.envelope.Envelope` of the MPCC's configuration, under the controller's
  ``eta`` at that step), and, where the road's peak friction differs from the believed one, the
  envelope under the road's;
* a corner tighter than the car's turning radius at full lock (``L / tan(delta_max)``);
* each axle's slip angle against its peak ``tan(pi / (2 C)) / B`` under the road's true ``eta``
  (SPEC §1 convention), with the time it spent past it in the window; full steering lock; failed
  MPCC solves in the window.

:func:`explain_crash` takes the steps as arrays (:class:`CrashSteps`), made from a race's
recorder rows (:func:`steps_from_rows`, what :func:`admpcc.race.summarize` does) or from a race's
MCAP log (:func:`steps_from_log`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .defaults import DT
from .model import ETA_NAMES, STATE_NAMES, ReferencePath, VehicleParams
from .model.envelope import Envelope
from .model.line import driving_line
from .model.vehicle import peak_slip, slip_angles
from .mpcc.settings import MPCCConfig

WINDOW_S = 2.0
"""Seconds before the crash that are searched for the corner, the slip and the solver failures."""
LOOKAHEAD_M = 10.0
"""Metres of centre line past the crash point that still count: a car that runs wide on the entry
leaves the track before the apex."""
STRAIGHT_RADIUS_M = 200.0
"""A stretch whose tightest centre-line radius is larger than this is called a straight."""
ENTRY_FRACTION = 0.5
"""A corner starts where its curvature reaches this share of the apex's."""
FULL_LOCK = 0.98
"""Share of ``delta_max`` reported as full steering lock."""
MU_MISMATCH = 0.02
"""Relative difference of the road's peak friction from the believed one that is reported."""


@dataclass(frozen=True)
class CrashSteps:
    """A race's control steps as arrays, each row the plant's state after the step.

    ``states`` (N, 7) in SPEC §1 order; ``theta`` progress on the lap and ``progress`` since the
    start, m; ``offset`` the signed lateral offset, m (> 0 left of the centre line); ``crashed``
    (N,) bool; ``eta_used`` (N, 7) the controller's ``eta`` of the step; ``eta_true`` (N, 7) the
    road's, or None (then the slip is judged against ``eta_used``); ``solver_ok`` (N,) bool;
    ``dt`` the control period, s.
    """

    states: np.ndarray
    theta: np.ndarray
    progress: np.ndarray
    offset: np.ndarray
    crashed: np.ndarray
    eta_used: np.ndarray
    eta_true: np.ndarray | None
    solver_ok: np.ndarray
    dt: float = DT


def steps_from_rows(rows: list[dict], dt: float = DT) -> CrashSteps:
    """The steps of :class:`admpcc.race.RaceRecorder` rows."""
    info = [r["info"] for r in rows]
    return CrashSteps(
        states=np.array([i["state"] for i in info], dtype=float).reshape(-1, 7),
        theta=np.array([i["theta"] for i in info], dtype=float),
        progress=np.array([i["progress"] for i in info], dtype=float),
        offset=np.array([i["lateral_offset"] for i in info], dtype=float),
        crashed=np.array([bool(i["crashed"]) for i in info]),
        eta_used=np.array([r["action"].eta for r in rows], dtype=float).reshape(-1, 7),
        eta_true=np.array([r["eta_true"] for r in rows], dtype=float).reshape(-1, 7),
        solver_ok=np.array([bool(r["action"].solver_ok) for r in rows]),
        dt=float(dt))


def steps_from_log(log) -> CrashSteps:
    """The steps of a decoded race log (:func:`admpcc.runlog.read_log`)."""

    s = log.steps
    n = log.n_steps

    def column(name: str, default: float) -> np.ndarray:
        return np.asarray(s.get(name, np.full(n, default)), dtype=float)

    return CrashSteps(
        states=np.column_stack([column(f"state.{k}", np.nan) for k in STATE_NAMES]).reshape(n, 7),
        theta=column("progress.theta", np.nan),
        progress=column("progress.progress", np.nan),
        offset=column("progress.lateral_offset", np.nan),
        crashed=column("progress.crashed", 0.0).astype(bool),
        eta_used=np.column_stack([column(f"eta.used.{k}", np.nan) for k in ETA_NAMES]).reshape(n, 7),
        eta_true=np.column_stack([column(f"eta.true.{k}", np.nan) for k in ETA_NAMES]).reshape(n, 7),
        solver_ok=column("timing.solver_ok", 1.0).astype(bool),
        dt=float(log.metadata.get("dt", DT)))


@dataclass(frozen=True)
class CrashAnalysis:
    """The facts :meth:`sentence` is written from (metres, m/s, degrees, seconds).

    ``corner_*`` are None on a straight; ``reached_corner`` says whether the car passed the
    corner's entry (``entry_speed`` is then the speed there, else the speed at the crash and
    ``corner_ahead_m`` how far ahead the entry was); ``envelope_speed`` is None where the
    believed ``eta`` is not finite; ``mu_road`` and ``envelope_road`` are the road's peak
    friction of the weaker axle there and the envelope under it, None where the road's ``eta``
    is unknown or within :data:`MU_MISMATCH` of the believed one.
    """

    progress_m: float
    theta_m: float
    lap: int
    side: str
    corner_radius_m: float | None
    corner_turn: str | None
    corner_apex_m: float | None
    reached_corner: bool
    corner_ahead_m: float
    entry_speed: float
    envelope_speed: float | None
    mu_believed: float | None
    mu_road: float | None
    envelope_road: float | None
    turning_radius_m: float
    front_past_peak_s: float
    rear_past_peak_s: float
    front_max_deg: float
    rear_max_deg: float
    front_peak_deg: float
    rear_peak_deg: float
    full_lock_s: float
    solver_failures: int
    window_s: float

    def sentence(self) -> str:
        """One factual sentence: where and on which edge, the corner, the speed against the
        envelope, then only the findings that apply (turning radius, slip, lock, failures)."""
        where = f"left the track at {self.progress_m:.0f} m"
        if self.lap > 0:
            where += f" (lap {self.lap + 1}, {self.theta_m:.0f} m into it)"
        where += f" on the {self.side} edge"
        speed = f"{self.entry_speed:.1f} m/s"
        if self.corner_radius_m is None:
            parts = [f"{where}, on a straight at {speed}"]
        else:
            outside = (self.corner_turn == "left") == (self.side == "right")
            corner = (f"a {self.corner_radius_m:.1f} m-radius {self.corner_turn}-hand corner "
                      f"(apex at {self.corner_apex_m:.0f} m)")
            head = f"{where}, the {'outside' if outside else 'inside'} of the corner: "
            if self.reached_corner:
                head += f"entered {corner} at {speed}"
            else:
                head += f"was at {speed} {self.corner_ahead_m:.0f} m before {corner}"
            if self.envelope_speed is not None and self.entry_speed > self.envelope_speed:
                head += (f"; the braking envelope at the believed mu {self.mu_believed:.2f} allowed "
                         f"{self.envelope_speed:.1f} m/s there")
            elif self.envelope_speed is not None:
                head += (f", within the braking envelope ({self.envelope_speed:.1f} m/s at the believed "
                         f"mu {self.mu_believed:.2f})")
            if self.envelope_road is not None:
                head += (f"; at the road's mu {self.mu_road:.2f} the envelope allowed "
                         f"{self.envelope_road:.1f} m/s")
            parts = [head]
            if self.corner_radius_m < self.turning_radius_m:
                parts.append(f"the corner is tighter than the car's {self.turning_radius_m:.1f} m "
                             "turning radius at full lock")
        for axle in ("front", "rear"):
            past = getattr(self, f"{axle}_past_peak_s")
            if past > 0:
                parts.append(f"{axle} tyres past their peak slip angle for {past:.1f} s (up to "
                             f"{getattr(self, f'{axle}_max_deg'):.1f} deg against "
                             f"{getattr(self, f'{axle}_peak_deg'):.1f} deg)")
        if self.front_past_peak_s == 0 and self.rear_past_peak_s == 0:
            parts.append("both axles within their peak slip angle")
        if self.full_lock_s > 0:
            parts.append(f"steering at full lock for {self.full_lock_s:.1f} s")
        if self.solver_failures:
            parts.append(f"{self.solver_failures} failed MPCC solve(s) in the last {self.window_s:.0f} s")
        return "; ".join(parts)


def _slip_angles(states: np.ndarray, params) -> tuple[np.ndarray, np.ndarray]:
    """``(alpha_f, alpha_r)`` rad of each row, the speed kept off zero."""
    x = states.T.copy()
    x[3] = np.maximum(x[3], 1e-3)
    return slip_angles(x, params)


def _peak_slip(eta: np.ndarray, axle: str) -> np.ndarray:
    """The peak slip angle of an axle, rad, per row of ``eta``."""
    return peak_slip(eta[:, 1], eta[:, 2]) if axle == "rear" else peak_slip(eta[:, 4], eta[:, 5])


class _Centreline:
    """The track's signed curvature, and the MPCC's viability envelope on its export grid."""

    def __init__(self, track, half_width: float | None, config, params):
        self.ref = ReferencePath.from_export(track.export(), half_width=half_width)
        self.kappa = self.ref.dx * self.ref.ddy - self.ref.dy * self.ref.ddx  # > 0: left-hand
        self.length = self.ref.length
        line = driving_line(self.ref, config.line_settings) if config.line else None
        self.envelope = Envelope(self.ref, line, params, config).at

    def curvature(self, theta: np.ndarray) -> np.ndarray:
        return self.ref.sample(self.kappa, theta)


def _corner(line: _Centreline, steps: CrashSteps, i0: int, ic: int, lap_shift: float) -> tuple[dict, int]:
    """The tightest corner from step ``i0``'s position to :data:`LOOKAHEAD_M` past the crash at
    ``ic`` (the :class:`CrashAnalysis` ``corner_*`` fields and ``reached_corner``), and the step
    whose speed is reported: the first at or past the corner's entry, else the crash."""
    win = slice(i0, ic + 1)
    p = np.arange(float(steps.progress[i0]), float(np.nanmax(steps.progress[win])) + LOOKAHEAD_M,
                  min(0.25, line.ref.ds))
    kappa = line.curvature(np.mod(p + lap_shift, line.length))
    apex = int(np.argmax(np.abs(kappa)))
    radius = 1.0 / max(abs(kappa[apex]), 1e-12)
    if radius > STRAIGHT_RADIUS_M:
        return {"corner_radius_m": None, "corner_turn": None, "corner_apex_m": None, "reached_corner": True,
                "corner_ahead_m": 0.0}, ic
    flat = np.nonzero(np.abs(kappa[:apex + 1]) < ENTRY_FRACTION * abs(kappa[apex]))[0]
    p_entry = p[flat[-1] + 1] if flat.size else p[0]
    passed = np.nonzero(steps.progress[win] >= p_entry)[0]
    reached = passed.size > 0
    return {"corner_radius_m": float(radius), "corner_turn": "left" if kappa[apex] > 0 else "right",
            "corner_apex_m": float(np.mod(p[apex] + lap_shift, line.length)), "reached_corner": reached,
            "corner_ahead_m": 0.0 if reached else float(p_entry - steps.progress[ic])}, \
        (i0 + int(passed[0]) if reached else ic)


def tyre_findings(steps: CrashSteps, win: slice, params) -> dict:
    """Slip against the peak per axle (against the road's ``eta`` where known), full lock and
    failed solves over the window: the :class:`CrashAnalysis` fields of the same names."""
    road = steps.eta_true if steps.eta_true is not None and np.isfinite(steps.eta_true[win]).all() \
        else steps.eta_used
    alpha_f, alpha_r = (np.abs(a) for a in _slip_angles(steps.states[win], params))
    peak_f, peak_r = _peak_slip(road[win], "front"), _peak_slip(road[win], "rear")
    lock = np.abs(steps.states[win, 6]) >= FULL_LOCK * params.delta_max
    return {"front_past_peak_s": float(np.sum(alpha_f > peak_f) * steps.dt),
            "rear_past_peak_s": float(np.sum(alpha_r > peak_r) * steps.dt),
            "front_max_deg": float(np.degrees(alpha_f.max())), "rear_max_deg": float(np.degrees(alpha_r.max())),
            "front_peak_deg": float(np.degrees(np.median(peak_f))),
            "rear_peak_deg": float(np.degrees(np.median(peak_r))),
            "full_lock_s": float(np.sum(lock) * steps.dt), "solver_failures": int(np.sum(~steps.solver_ok[win]))}


def analyse_crash(steps: CrashSteps, track, params=None, half_width: float | None = None,
                  config=None) -> CrashAnalysis | None:
    """The facts of the crash in ``steps`` (None if the car did not crash) on ``track``
    (:class:`admpcc.Track`, as raced: scaled, with the race's ``half_width``, None: the track's
    own widths). The envelope is that of the MPCC of ``config``
    (:class:`admpcc.mpcc.MPCCConfig`, default: its defaults); ``params`` default to
    :class:`admpcc.VehicleParams`."""

    if steps.states.shape[0] != steps.crashed.shape[0]:
        raise ValueError(f"steps disagree in length: {steps.states.shape[0]} states, "
                         f"{steps.crashed.shape[0]} crash flags")
    if not steps.crashed.any():
        return None
    params = params or VehicleParams()
    line = _Centreline(track, half_width, config or MPCCConfig(), params)
    ic = int(np.argmax(steps.crashed))
    i0 = max(0, ic - round(WINDOW_S / steps.dt))
    lap_shift = float(steps.theta[i0] - steps.progress[i0])  # lap theta = progress + lap_shift (mod length)
    corner, i_entry = _corner(line, steps, i0, ic, lap_shift)

    theta_entry = float(np.mod(steps.progress[i_entry] + lap_shift, line.length))
    eta_b = steps.eta_used[i_entry]
    envelope = line.envelope(theta_entry, eta_b)
    mu_b = float(min(eta_b[0], eta_b[3]))
    mu_road = envelope_road = None
    if steps.eta_true is not None and np.isfinite(steps.eta_true[i_entry]).all():
        eta_r = steps.eta_true[i_entry]
        if not abs(min(eta_r[0], eta_r[3]) - mu_b) <= MU_MISMATCH * abs(mu_b):
            mu_road = float(min(eta_r[0], eta_r[3]))
            if corner["corner_radius_m"] is not None:
                envelope_road = line.envelope(theta_entry, eta_r)
    p_crash = float(steps.progress[ic])
    return CrashAnalysis(
        progress_m=p_crash, theta_m=float(np.mod(p_crash + lap_shift, line.length)),
        lap=int((p_crash + lap_shift) // line.length), side="left" if steps.offset[ic] > 0 else "right",
        **corner, entry_speed=float(steps.states[i_entry, 3]), envelope_speed=envelope,
        mu_believed=mu_b if envelope is not None else None, mu_road=mu_road, envelope_road=envelope_road,
        turning_radius_m=(params.lf + params.lr) / math.tan(params.delta_max),
        **tyre_findings(steps, slice(i0, ic + 1), params), window_s=float((ic - i0) * steps.dt))


def explain_crash(steps: CrashSteps, track, params=None, half_width: float | None = None,
                  config=None) -> str | None:
    """The sentence of :meth:`CrashAnalysis.sentence`, or None if the car did not crash; the
    arguments of :func:`analyse_crash`."""
    analysis = analyse_crash(steps, track, params, half_width, config)
    return None if analysis is None else analysis.sentence()
