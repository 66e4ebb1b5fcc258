"""A driveable line through the corridor.

The centre line is not a path the car can always follow: at x 0.25 real circuits have hairpins of
1.4-4 m centre-line radius, tighter than the car's turning circle (``L / tan(delta_max)``, 5.4 m),
and clothoid entries whose curvature grows faster than the steering rate limit allows at any speed
above a few m/s. The speed the car can carry through a corner is a property of the line it can
drive there, not of the centre line. :func:`driving_line` finds such a line once per track: the
lateral offset ``n`` (left of the centre line, m) on a grid of about :attr:`LineSettings.spacing`
metres that minimises::

    sum_k h_k [kappa_k^2 + rate_weight kappa'_k^2 + offset_weight n_k^2]

under ``-(w_right - margin) <= n <= w_left - margin`` (and at most half way to each corner's
centre of curvature on the inside, where the offset points would bunch and fold), with
``kappa`` the line's discrete (Menger) curvature, ``kappa'`` its derivative along the line and
``h_k`` the line's point spacing: the smoothest, least-curved line that stays near the centre
line (``offset_weight``) where curvature does not demand otherwise. The line is the periodic
cubic spline through the optimised points, parametrised by the centre line's ``theta``.

The speed envelope along the line is :mod:`admpcc.model.envelope`'s.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from .. import settings as check
from ..provenance import cache_folder
from .reference import ReferencePath


@dataclass(frozen=True)
class LineSettings:
    """How :func:`driving_line` trades curvature, smoothness and distance from the centre line."""

    spacing: float = 0.5
    """Grid spacing along the centre line, m: fine enough for a 2 m hairpin (at 1 m the spline
    through the optimised points overshoots there and turns tighter than they do)."""
    margin: float = 0.75
    """Distance kept between the line and either edge, m (the MPCC's ``boundary_margin`` plus
    room for the plan to move about the line)."""
    rate_weight: float = 25.0
    """Weight of the curvature's derivative along the line, m^2: a curvature that changes over
    about 5 m costs as much as the curvature itself, the length a steering rate of 0.4 rad/s
    needs to reach full lock at 5 m/s."""
    offset_weight: float = 1e-3
    """Weight of the offset, per m^2: small, so that the line leaves the centre line wherever that
    lowers its curvature noticeably, and stays on it on straights."""

    def __post_init__(self):
        check.check_fields(self, {"spacing": check.positive, "margin": check.non_negative,
                                  "rate_weight": check.non_negative, "offset_weight": check.non_negative})


def _offset(ref, settings: LineSettings) -> np.ndarray:
    """The optimal offset ``n`` on a grid of every ``stride``-th point of ``ref.theta``, and
    that stride."""
    # CasADi and SciPy only where a line is computed: LineSettings is part of every scenario's
    # settings, which load without the solvers.
    import casadi as ca

    stride = max(int(round(settings.spacing / ref.ds)), 1)
    theta = ref.theta[::stride]
    xc, yc, cphi, sphi, wl, wr = ref.evaluate(theta)
    kappa_c = (ref.dx * ref.ddy - ref.dy * ref.ddx)[::stride]
    # Never past the centre of curvature on the inside: there the offset lines fold.
    inner = 0.5 / np.maximum(np.abs(kappa_c), 1e-9)
    hi = np.maximum(np.minimum(wl - settings.margin, np.where(kappa_c > 0, inner, np.inf)), 0.0)
    lo = np.minimum(-np.minimum(wr - settings.margin, np.where(kappa_c < 0, inner, np.inf)), 0.0)
    n = ca.SX.sym("n", theta.size)
    px, py = xc - sphi * n, yc + cphi * n  # along the left normal (-sin Phi, cos Phi)
    ax, ay = px - _roll(px, 1), py - _roll(py, 1)  # P_k - P_{k-1}
    bx, by = _roll(px, -1) - px, _roll(py, -1) - py  # P_{k+1} - P_k
    la, lb = ca.sqrt(ax**2 + ay**2), ca.sqrt(bx**2 + by**2)
    kappa = 2 * (ax * by - ay * bx) / (la * lb * ca.sqrt((ax + bx)**2 + (ay + by)**2))
    dkappa = (_roll(kappa, -1) - kappa) / lb
    cost = ca.sum1(0.5 * (la + lb) * (kappa**2 + settings.rate_weight * dkappa**2
                                     + settings.offset_weight * n**2))
    solver = ca.nlpsol("line", "ipopt", {"x": n, "f": cost},
                       {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-8,
                                                        "max_iter": 500}})
    sol = solver(x0=np.zeros(theta.size), lbx=lo, ubx=hi)
    if not solver.stats()["success"]:
        raise RuntimeError(f"the driving line's optimisation failed ({solver.stats()['return_status']})")
    return np.asarray(sol["x"]).ravel(), stride


_ARRAYS = ("x", "y", "dx", "dy", "ddx", "ddy", "offset", "sigma", "kappa", "dkappa", "s", "s_length")


def _line_arrays(ref, settings: LineSettings) -> dict:
    from scipy.interpolate import CubicSpline

    coarse, stride = _offset(ref, settings)
    knots = np.append(ref.theta[::stride], ref.length)
    xc, yc, cphi, sphi, _, _ = ref.evaluate(knots)
    n = np.append(coarse, coarse[0])
    # The line is the periodic cubic spline through the optimised points, by centre-line theta.
    xs, ys = (CubicSpline(knots, np.append(v[:-1], v[0]), bc_type="periodic")
              for v in (xc - sphi * n, yc + cphi * n))
    px, py, dx, dy, ddx, ddy = (f(ref.theta, k) for k in range(3) for f in (xs, ys))
    sigma = np.hypot(dx, dy)
    kappa = (dx * ddy - dy * ddx) / sigma**3
    s = np.concatenate([[0.0], np.cumsum(0.5 * (sigma + np.roll(sigma, -1)) * ref.ds)])
    return {"x": px, "y": py, "dx": dx, "dy": dy, "ddx": ddx, "ddy": ddy,
            # the line point's distance from its centre-line point, for the widths
            "offset": -ref.dy * (px - ref.x) + ref.dx * (py - ref.y), "sigma": sigma,
            "kappa": kappa, "dkappa": (np.roll(kappa, -1) - np.roll(kappa, 1)) / (2 * ref.ds * sigma),
            "s": s[:-1], "s_length": np.float64(s[-1])}


def driving_line(ref, settings: LineSettings = LineSettings()) -> dict:
    """The line of :mod:`admpcc.model.line` for the centre line ``ref``
    (:class:`admpcc.model.ReferencePath`), parametrised by the centre line's ``theta``; cached in
    memory for the process and on disk in ``cache_folder("lines")`` (numpy arrays, keyed by the
    centre line, its widths, the settings and this module's source), since the optimisation
    takes seconds on a long circuit.

    Returns ``path``, a :class:`ReferencePath` on ``ref``'s grid whose points are the line's
    (``dx, dy, ddx, ddy`` its derivatives by ``theta``, not by its own arc length; the widths
    those from the line to the edges); ``offset`` (m, left of the centre line), ``sigma`` (line
    metres per centre-line metre), ``kappa`` (1/m, > 0 turning left) and ``dkappa`` (by the
    line's arc length, 1/m^2) at each point of ``ref.theta``; ``s``, the line's arc length
    there (from its point at ``theta = 0``), and ``s_length``, its lap."""

    h = hashlib.sha256(Path(__file__).read_bytes() + repr(sorted(asdict(settings).items())).encode())
    for v in (ref.x, ref.y, ref.dx, ref.dy, ref.w_left, ref.w_right, [ref.length]):
        h.update(np.ascontiguousarray(v, dtype=float).tobytes())
    key = h.hexdigest()[:24]
    if key not in _LINES:
        file = cache_folder("lines") / f"line_{key}.npz"
        try:
            with np.load(file, allow_pickle=False) as f:
                arrays = {k: f[k] for k in _ARRAYS}
        except (OSError, KeyError, ValueError):
            arrays = _line_arrays(ref, settings)
            file.parent.mkdir(parents=True, exist_ok=True)
            part = file.with_name(f"{file.stem}.{os.getpid()}.part.npz")
            np.savez(part, **arrays)
            os.replace(part, file)
        line = {k: arrays[k] for k in _ARRAYS[6:]}
        line["s_length"] = float(arrays["s_length"])
        line["path"] = ReferencePath(
            theta=ref.theta, **{k: arrays[k] for k in _ARRAYS[:6]},
            phi=np.unwrap(np.arctan2(arrays["dy"], arrays["dx"])),
            w_left=ref.w_left - arrays["offset"], w_right=ref.w_right + arrays["offset"],
            length=ref.length)
        _LINES[key] = line
    return _LINES[key]


_LINES: dict[str, dict] = {}


def _roll(v, shift: int):
    """``v`` rotated by ``shift`` places (periodic), for CasADi column vectors: element ``k`` of
    the result is element ``k - shift`` of ``v``."""
    import casadi as ca

    size = v.shape[0]
    shift %= size
    return ca.vertcat(v[size - shift:], v[:size - shift]) if shift else v


def drivability(ref, params, delta_max: float = 0.4189, settings: LineSettings = LineSettings()) -> dict:
    """Whether a car of ``params`` (turning radius ``L / tan(delta_max)`` at full lock) can drive
    round every corner of ``ref`` inside its corridor: the tightest radius of the centre line, of
    the driving line with ``settings`` (the MPCC's), and of the least-curved line with no margin
    and almost no pull to the centre line (the centre of mass up to the edge, the plant's own
    limit), with where along the centre line each is (m). A corner whose least-curved line is
    tighter than the turning radius cannot be driven at any speed."""

    kappa_c = np.abs(ref.dx * ref.ddy - ref.dy * ref.ddx)
    out = {"turning_radius_m": (params.lf + params.lr) / np.tan(delta_max),
           "centre": (1.0 / kappa_c.max(), float(ref.theta[np.argmax(kappa_c)]))}
    widest = replace(settings, margin=0.0, offset_weight=1e-6)  # least curvature, edge to edge
    for name, s in (("line", settings), ("edge", widest)):
        k = np.abs(driving_line(ref, s)["kappa"])
        out[name] = (1.0 / k.max(), float(ref.theta[np.argmax(k)]))
    out["drivable"] = out["line"][0] >= out["turning_radius_m"]
    out["drivable_at_edge"] = out["edge"][0] >= out["turning_radius_m"]
    return out
