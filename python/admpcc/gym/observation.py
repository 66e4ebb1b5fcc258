"""What the agent sees and sends: the observation and action spaces, and the step's accounting.

Observation (``float32``, one row per car; :func:`observation_names` gives the names):

* the state ``[X, Y, phi, vx, vy, r, delta]`` (m, m, rad, m/s, m/s, rad/s, rad; SPEC §1);
* ``e_c`` and ``e_l``, the paper's contour and lag errors (m; ``e_c > 0`` right of the centre
  line) against the centre-line point at the car's progress ``theta``. The simulator's ``theta``
  is the nearest centre-line point (SPEC §2), so ``e_l`` stays within the reference grid's
  interpolation error of zero: it is there so that the pair matches the MPCC's;
* ``heading_error``, ``phi`` minus the centre line's tangent angle, wrapped to ``[-pi, pi)``;
* ``lap_fraction``, ``theta / L`` in ``[0, 1)``;
* ``kappa_<d>m``: the centre line's signed curvature (1/m, positive turning left) at each
  preview distance ``d`` ahead of ``theta`` (linear between the reference grid's points).

Action: ``[ddelta, Fa]`` scaled to ``[-1, 1]``: ``-1 .. 1`` spans ``+-ddelta_max`` rad/s and
``+-accel_max * m`` N of :class:`admpcc.VehicleParams` (SPEC §1). Values beyond are clipped; the
plant also limits ``ddelta`` where the steering reaches its stop ``delta_max``.

Reward: the progress along the centre line in the step (m; negative backwards), minus the crash
penalty in the step that leaves the track.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from ..model import STATE_NAMES, VehicleParams
from ..model.reference import contour_lag
from .course import Course

__all__ = ["ERROR_NAMES", "action_space", "advance", "observation_names", "observation_space", "observe",
           "to_inputs"]

ERROR_NAMES = ("e_c", "e_l", "heading_error", "lap_fraction")
"""The track-relative entries after the state."""


def observation_names(preview) -> tuple[str, ...]:
    """Names of the observation's entries for the preview distances ``preview`` (m)."""
    return (*STATE_NAMES, *ERROR_NAMES, *(f"kappa_{d:g}m" for d in preview))


def observation_space(preview, params: VehicleParams) -> spaces.Box:
    """The observation's ``Box``: ``vx >= 0``, ``|delta| <= delta_max``, the heading error in
    ``[-pi, pi]``, the lap fraction in ``[0, 1]``; everything else unbounded."""
    n = len(observation_names(preview))
    low, high = np.full(n, -np.inf), np.full(n, np.inf)
    low[3] = 0.0
    low[6], high[6] = -params.delta_max, params.delta_max
    low[9], high[9] = -np.pi, np.pi
    low[10], high[10] = 0.0, 1.0
    return spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)


def action_space() -> spaces.Box:
    """``[ddelta, Fa]`` scaled to ``[-1, 1]``."""
    return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)


def to_inputs(action, shape: tuple[int, ...], params: VehicleParams) -> np.ndarray:
    """The plant inputs ``u`` (rad/s, N) of scaled actions of ``shape`` (``(2,)`` or ``(N, 2)``),
    clipped to ``[-1, 1]``; a wrong type, shape or a non-finite entry is a clear error."""
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"action must be numbers [ddelta, Fa] in [-1, 1] of shape {shape}, "
                        f"got {type(action).__name__}") from None
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape} ([ddelta, Fa] in [-1, 1]), got shape {a.shape}")
    bad = ~np.isfinite(a)
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"action must be finite, got {a[where]} at index {where}")
    return np.clip(a, -1.0, 1.0) * np.array([params.ddelta_max, params.accel_max * params.m])


def advance(theta_prev: np.ndarray, theta: np.ndarray, length: float) -> np.ndarray:
    """Progress (m) from ``theta_prev`` to ``theta`` over one step, unwrapped across the start
    line with the Rust core's rule, so that summing it reproduces ``Sim.progress`` exactly."""
    d = theta - theta_prev
    return np.where(d > 0.5 * length, d - length, np.where(d < -0.5 * length, d + length, d))


def observe(course: Course, states: np.ndarray, theta: np.ndarray, preview: np.ndarray) -> np.ndarray:
    """Observations (N, 11 + len(preview)) of cars in ``states`` (N, 7) at progress ``theta`` (N,)."""
    xc, yc, cos_phi, sin_phi, _, _ = course.reference.evaluate(theta)
    x, y = states[:, 0], states[:, 1]
    e_c, e_l = contour_lag(x, y, xc, yc, cos_phi, sin_phi)
    # Contiguous copies: numpy's SIMD loops then give each car the same bits at any N.
    phi = np.ascontiguousarray(states[:, 2])
    heading = np.remainder(phi - np.arctan2(sin_phi, cos_phi) + np.pi, 2.0 * np.pi) - np.pi
    out = np.empty((len(theta), 11 + len(preview)), dtype=np.float32)
    out[:, :7] = states
    out[:, 7], out[:, 8], out[:, 9] = e_c, e_l, heading
    out[:, 10] = theta / course.length
    out[:, 11:] = course.curvature_ahead(theta, preview)
    return out
