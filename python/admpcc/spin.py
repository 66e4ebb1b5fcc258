"""A car that has spun: when a race ends for it, where the spin began, and why, in one sentence.

The plant never reverses, and a corridor of a few metres is narrower than the car's U-turn at
full lock (about 10.7 m across): a car that has turned against the track cannot come back, and a
race that goes on lets it crawl the wrong way until it leaves the track somewhere else, far from
where it went wrong. :class:`SpinWatch` ends the race instead when either holds:

* the heading is more than :data:`SPIN_HEADING_DEG` off the track's direction (the centre
  line's tangent where the car is) for :data:`SPIN_HOLD_S` seconds;
* the progress has fallen :data:`SPIN_BACK_M` metres below the furthest it reached (the car
  drives the wrong way).

A slide that stays under the angle, or comes back within the hold time, is not a spin. The spin
began at the furthest progress the car reached: it never got further, and driving the wrong way
is never counted as progress. :func:`explain_spin` writes the reason from the recorded steps:
the speed before and at the end, the heading reached, the road's friction against the
controller's belief, the tyres past their peak and the failed solves of the seconds before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .crash import WINDOW_S, CrashSteps, tyre_findings
from .model import VehicleParams

SPIN_HEADING_DEG = 100.0
"""Heading off the track's direction, degrees, past which the car is turned against the track:
beyond a right angle, where no forward path inside a corridor narrower than a U-turn leads back."""
SPIN_HOLD_S = 0.5
"""Seconds the heading must stay past :data:`SPIN_HEADING_DEG`: a brief slide through it is not
a spin."""
SPIN_BACK_M = 10.0
"""Metres of progress lost below the furthest reached that mean driving the wrong way (more than
the few centimetres a car sliding sideways loses)."""
SLIDE_DEG = 30.0
"""The sentence times the turn from the last step with the heading within this of the track's."""


def heading_error(track, state, theta: float) -> float:
    """The car's heading off the centre line's direction at ``theta``, radians in ``(-pi, pi]``."""
    _, _, dx, dy, _, _ = track.point(float(theta))
    return float(math.remainder(float(state[2]) - math.atan2(dy, dx), 2.0 * math.pi))


class SpinWatch:
    """Watches a race step by step (:meth:`update`) for a spin (module docstring)."""

    def __init__(self, track, dt: float, heading_deg: float = SPIN_HEADING_DEG, hold_s: float = SPIN_HOLD_S,
                 back_m: float = SPIN_BACK_M):
        self.track, self.limit, self.back_m = track, math.radians(heading_deg), back_m
        self.hold = max(1, round(hold_s / dt))
        self.spun, self.furthest, self.furthest_step, self.step = False, -math.inf, -1, -1
        self._against = 0

    def update(self, state, theta: float, progress: float) -> bool:
        """Take the plant's state after one more step; whether the car has now spun."""
        self.step += 1
        if progress > self.furthest:
            self.furthest, self.furthest_step = float(progress), self.step
        self._against = self._against + 1 if abs(heading_error(self.track, state, theta)) > self.limit else 0
        self.spun = self._against >= self.hold or progress < self.furthest - self.back_m
        return self.spun


@dataclass(frozen=True)
class SpinAnalysis:
    """The facts :meth:`sentence` is written from (metres, m/s, degrees, seconds): where the spin
    began, the speed where the car last pointed along the track (within :data:`SLIDE_DEG`) and at
    the end, the largest heading off the track and the time since then."""

    progress_m: float
    theta_m: float
    lap: int
    speed_before: float
    speed_end: float
    heading_max_deg: float
    seconds: float
    mu_road: float | None
    mu_believed: float | None
    tyres: dict
    window_s: float

    def sentence(self) -> str:
        where = f"spun at {self.progress_m:.0f} m"
        if self.lap > 0:
            where += f" (lap {self.lap + 1}, {self.theta_m:.0f} m into it)"
        parts = [f"{where}: at {self.speed_before:.1f} m/s it turned {self.heading_max_deg:.0f} deg against "
                 f"the track in {self.seconds:.1f} s, ending at {self.speed_end:.1f} m/s"]
        if self.mu_road is not None and self.mu_believed is not None:
            parts.append(f"road mu {self.mu_road:.2f}, believed {self.mu_believed:.2f}")
        t = self.tyres
        for axle in ("front", "rear"):
            if t[f"{axle}_past_peak_s"] > 0:
                parts.append(f"{axle} tyres past their peak slip angle for {t[f'{axle}_past_peak_s']:.1f} s (up to "
                             f"{t[f'{axle}_max_deg']:.0f} deg against {t[f'{axle}_peak_deg']:.1f} deg)")
        if t["full_lock_s"] > 0:
            parts.append(f"steering at full lock for {t['full_lock_s']:.1f} s")
        if t["solver_failures"]:
            parts.append(f"{t['solver_failures']} failed MPCC solve(s) in the {self.window_s:.0f} s before")
        return "; ".join(parts)


def analyse_spin(steps: CrashSteps, start: int, track, params=None) -> SpinAnalysis:
    """The facts of a spin that began at step ``start`` (the furthest progress) and was seen at
    the last of ``steps``, on ``track`` as raced."""
    params = params or VehicleParams()
    end = steps.states.shape[0] - 1
    i0 = max(0, start - round(WINDOW_S / steps.dt))
    heading = np.array([abs(heading_error(track, steps.states[i], steps.theta[i])) for i in range(i0, end + 1)])
    aligned = np.nonzero(heading < math.radians(SLIDE_DEG))[0]
    slide = i0 + (int(aligned[-1]) if aligned.size else 0)  # the last step still along the track
    lap_shift = float(steps.theta[start] - steps.progress[start])
    length = track.length
    p = float(steps.progress[start])
    mu_road = mu_believed = None
    if steps.eta_true is not None and np.isfinite(steps.eta_true[start]).all():
        mu_road = float(min(steps.eta_true[start][0], steps.eta_true[start][3]))
    if np.isfinite(steps.eta_used[start]).all():
        mu_believed = float(min(steps.eta_used[start][0], steps.eta_used[start][3]))
    return SpinAnalysis(
        progress_m=p, theta_m=float(np.mod(p + lap_shift, length)), lap=int((p + lap_shift) // length),
        speed_before=float(steps.states[slide, 3]), speed_end=float(steps.states[end, 3]),
        heading_max_deg=float(np.degrees(heading.max())), seconds=float((end - slide) * steps.dt),
        mu_road=mu_road, mu_believed=mu_believed, tyres=tyre_findings(steps, slice(i0, end + 1), params),
        window_s=float((start - i0) * steps.dt))


def explain_spin(steps: CrashSteps, start: int, track, params=None) -> str:
    """The sentence of :meth:`SpinAnalysis.sentence` (the arguments of :func:`analyse_spin`)."""
    return analyse_spin(steps, start, track, params).sentence()
