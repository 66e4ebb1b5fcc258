"""The Diff-MPCC's performance cost ``l`` (paper eq. 6, SPEC §5), stage by stage.

``l(q) = sum_{i<H} l_i`` with ``l_i = 0.01 e_c^2 + e_l^2 - 400 v̄_i`` at the closed loop's
``(x̄_{i+1}, θ̄_{i+1})``: ``e_c, e_l`` the paper's contour and lag errors against the track's own
spline (not the MPCC's linearisation). With ``t = (Xc', Yc')`` and ``Phi' = (Xc' Yc'' - Yc'
Xc'') / |t|^2``: ``de_c/dθ = -Phi' e_l`` and ``de_l/dθ = Phi' e_c + |t|``.
"""

from __future__ import annotations

import numpy as np

from ..defaults import W_CONTOUR, W_LAG, W_PROGRESS
from ..model import NX
from ..model.reference import contour_lag


def stage_cost(track, x: np.ndarray, theta: float, v: float):
    """``l_i`` at ``(x, theta)`` with progress rate ``v``; and its partial derivatives in ``x``,
    ``theta`` and ``v``."""
    xc, yc, dx, dy, ddx, ddy = track.point(theta)
    norm = np.hypot(dx, dy)
    c, s = dx / norm, dy / norm
    dphi = (dx * ddy - dy * ddx) / norm**2
    e_c, e_l = contour_lag(x[0], x[1], xc, yc, c, s)
    dl_dx = np.zeros(NX)
    dl_dx[0] = 2 * W_CONTOUR * e_c * s - 2 * W_LAG * e_l * c
    dl_dx[1] = -2 * W_CONTOUR * e_c * c - 2 * W_LAG * e_l * s
    dl_dtheta = -2 * W_CONTOUR * e_c * dphi * e_l + 2 * W_LAG * e_l * (dphi * e_c + norm)
    return W_CONTOUR * e_c**2 + W_LAG * e_l**2 - W_PROGRESS * v, dl_dx, dl_dtheta, -W_PROGRESS
