"""The MPCC's reference path: the track's centre line on a uniform arc-length grid.

``theta`` is progress along the centre line (arc length, m) and ``Phi`` the tangent angle, as in
``admpcc.mpcc``. The arrays come from the Rust core's ``Track.export()``; between grid points the
position and tangent are cubic Hermite interpolants, evaluated by the Rust core
(:class:`admpcc._sim.Reference`) every control period and every ``P_j`` solve (the per-stage
linearisation of ``admpcc.mpcc``, the local progress search of SPEC §2); the braking-speed
profile of the terminal rows is numpy.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .. import _sim


def contour_lag(X, Y, xc, yc, cos_phi, sin_phi):
    """Contour and lag errors ``(e_c, e_l)`` of the point ``(X, Y)`` against the centre-line
    point ``(xc, yc)`` with tangent angle ``Phi`` (paper §II-B; ``e_c > 0`` right of the line,
    ``e_l > 0`` behind the point): numpy or CasADi arguments alike."""
    ex, ey = X - xc, Y - yc
    return sin_phi * ex - cos_phi * ey, -cos_phi * ex - sin_phi * ey


@dataclass(frozen=True)
class ReferencePath:
    """Centre line sampled on a uniform arc-length grid ``theta`` over ``[0, length)``.

    ``dx, dy`` and ``ddx, ddy`` are the first and second derivatives with respect to arc length,
    ``phi`` the (unwrapped) tangent angle and ``w_left, w_right`` the half widths. Between grid
    points, position and tangent are cubic Hermite interpolants of these arrays.
    """

    theta: np.ndarray
    x: np.ndarray
    y: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    ddx: np.ndarray
    ddy: np.ndarray
    phi: np.ndarray
    w_left: np.ndarray
    w_right: np.ndarray
    length: float

    @classmethod
    def from_export(cls, d: dict, half_width: float | None = None) -> "ReferencePath":
        """Build from ``Track.export()``: the arrays above under their names, ``length`` optional.

        ``half_width`` replaces both widths by one constant (the paper scenario's 4 m).
        """
        arrays = {k: np.asarray(d[k], dtype=float) for k in
                  ("theta", "x", "y", "dx", "dy", "ddx", "ddy", "phi", "w_left", "w_right")}
        theta = arrays["theta"]
        if half_width is not None:
            arrays["w_left"] = arrays["w_right"] = np.full(theta.size, float(half_width))
        length = float(d["length"]) if "length" in d else float(theta[1] - theta[0]) * theta.size
        return cls(length=length, **arrays)

    @property
    def ds(self) -> float:
        return self.length / self.theta.size

    def _cell(self, theta):
        s = np.mod(np.asarray(theta, dtype=float), self.length) / self.ds
        i0 = np.minimum(np.floor(s).astype(int), self.theta.size - 1)
        return i0, (i0 + 1) % self.theta.size, s - i0

    @cached_property
    def _core(self):
        return _sim.Reference(self.x, self.y, self.dx, self.dy, self.ddx, self.ddy, self.w_left,
                              self.w_right, self.length)

    def _lerp(self, p, cell):
        i0, i1, t = cell
        return (1 - t) * p[i0] + t * p[i1]

    def sample(self, values: np.ndarray, theta):
        """Linear interpolation at ``theta`` of an array given on the grid."""
        return self._lerp(values, self._cell(theta))

    def evaluate(self, theta):
        """Position ``xc, yc``, unit tangent ``cos Phi, sin Phi`` and half widths at ``theta``."""
        theta = np.asarray(theta, dtype=float)
        return tuple(v.reshape(theta.shape) for v in self._core.evaluate(theta.ravel()))

    def stage_rows(self, theta, *grids) -> np.ndarray:
        """The MPCC's per-stage reference rows at ``theta`` (1-D): ``(theta.size, 7 + len(grids))``
        of ``xc, yc, cos Phi, sin Phi, theta, w_left, w_right`` (:meth:`evaluate`) and the
        value of each of ``grids`` (arrays on the grid) at ``theta`` (:meth:`sample`)."""
        return self._core.stage_rows(np.asarray(theta, dtype=float), grids)

    def pose(self, theta: float) -> tuple[float, float, float]:
        """Centre-line point and tangent angle at ``theta``, for placing the car on the line."""
        xc, yc, cphi, sphi, _, _ = self.evaluate(theta)
        return float(xc), float(yc), float(np.arctan2(sphi, cphi))

    def project(self, X: float, Y: float, theta_guess: float, window=(-5.0, 25.0)) -> float:
        """Progress of the centre-line point nearest to ``(X, Y)``, searched near ``theta_guess``.

        A scan of the grid points in ``theta_guess + window`` finds the basin (a local search, as
        SPEC §2 asks: the global nearest point may lie on another part of the track); Newton steps
        on the squared distance refine it. Returns a value in ``[0, length)``.
        """
        cand = theta_guess + np.arange(window[0], window[1], self.ds)
        i0 = self._cell(cand)[0]
        th = cand[np.argmin((self.x[i0] - X) ** 2 + (self.y[i0] - Y) ** 2)]
        return float(np.mod(self._core.refine([X], [Y], [th], self.ds, 3)[0], self.length))

    def refine(self, X, Y, theta) -> np.ndarray:
        """Nearest-point progress of points ``(X, Y)`` a few metres from their guesses ``theta``
        (Newton steps on the squared distance, each clipped to 2 m; the result is not wrapped
        to one lap)."""
        theta = np.asarray(theta, dtype=float)
        return self._core.refine(np.ravel(X), np.ravel(Y), theta.ravel(), 2.0, 2).reshape(theta.shape)
