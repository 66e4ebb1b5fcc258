"""The grip a control period proves: the tyres' lateral forces from the car's measured motion.

Over one period the single-track model's lateral equations (SPEC §1) give, from the mean lateral
and yaw accelerations alone (no tyre model, no friction assumed),

    A = m (vy1 - vy0) / dt + m mean(vx r) = mean(Fry + Ffy cos delta)
    B = Iz (r1 - r0) / dt                  = mean(lf Ffy cos delta - lr Fry)
    mean(Fry) = (lf A - B) / L          mean(Ffy cos delta) = (lr A + B) / L

No tyre gives more than its peak (``|Fy| <= D Fz``), and a mean is no larger than the largest
value it averages, so the road under the car held at least ``max(|mean Fry| / Fz_r, |mean Ffy cos
delta| / Fz_f)``: a lower bound on the peak friction whether or not the tyres reached their peak.
``mean(vx r)`` is the trapezoid of the period's ends, which errs by the curvature of ``vx r`` over
50 ms; the bound gives that back through ``GripSettings.verify_margin``.
"""

from __future__ import annotations

import numpy as np

from ..model import VehicleParams

VERIFY_VX_MIN = 3.0
"""Below this speed (m/s, twice the kinematic blend's top, SPEC §1) the lateral equations above
are not the plant's, and a period proves nothing."""


def produced_friction(x0, x1, dt: float, params: VehicleParams | None = None) -> float:
    """The peak friction that the period from state ``x0`` to ``x1`` (``dt`` s later) proves
    the road had (module docstring); NaN where it proves nothing (slow, or not finite)."""
    p = params or VehicleParams()
    x0, x1 = np.asarray(x0, dtype=float), np.asarray(x1, dtype=float)
    if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(x1)) and dt > 0
            and min(x0[3], x1[3]) >= VERIFY_VX_MIN):
        return float("nan")
    fz_f, fz_r = p.axle_loads()
    a = p.m * (x1[4] - x0[4]) / dt + p.m * 0.5 * (x0[3] * x0[5] + x1[3] * x1[5])
    b = p.Iz * (x1[5] - x0[5]) / dt
    rear, front = (p.lf * a - b) / p.L, (p.lr * a + b) / p.L
    return float(max(abs(rear) / fz_r, abs(front) / fz_f))
