"""The circuit and its surface as the environments use them.

A :class:`Course` wraps the Rust :class:`admpcc.Track` with the MPCC's reference grid
(:class:`admpcc.model.ReferencePath`: the centre-line point and tangent at any progress, for all
cars in one Rust call), the centre line's curvature on that grid and the outline that
:func:`admpcc.plots.draw_track` draws. :func:`load_course` and :func:`make_surface` turn the
specs of :class:`admpcc.gym.RaceSettings` and of the reset options into these objects.
"""

from __future__ import annotations

import os

import numpy as np

from .._sim import SurfaceMap, Track
from ..model import ReferencePath
from ..runlog import TrackGeometry
from ..tracks import TrackNotFoundError, resolve_track

__all__ = ["Course", "load_course", "make_surface"]


class Course:
    """A circuit: ``track`` (the Rust spline), ``length`` (m), ``half_width`` (m, or None for
    the CSV's widths), ``reference`` (its centre line on a uniform grid) and ``kappa`` (the
    signed curvature, 1/m, positive to the left, on the same grid: ``theta_k = k L / n``)."""

    def __init__(self, track: Track, half_width: float | None = None):
        self.track = track
        self.length = float(track.length)
        self.half_width = half_width
        self._export = track.export()
        self.reference = ReferencePath.from_export(self._export, half_width=half_width)
        self.kappa = np.asarray(self._export["kappa"], dtype=float)
        self._dkappa = np.diff(self.kappa, append=self.kappa[:1])  # to the next grid point, over the start
        self._ds = self.length / self.kappa.size

    def curvature_ahead(self, theta: np.ndarray, distances: np.ndarray) -> np.ndarray:
        """Curvature (N, len(distances)), 1/m, at ``theta + distances`` for progress ``theta``
        (N,): linear between the grid's points, over the start line into the next lap."""
        s = (theta[:, None] + distances) * (1.0 / self._ds)
        cell = np.floor(s)
        i = cell.astype(np.intp) % self.kappa.size
        return self.kappa[i] + (s - cell) * self._dkappa[i]

    def start_states(self, theta0, vx0) -> np.ndarray:
        """States (n, 7) on the centre line at progress ``theta0`` (m), heading along it at
        ``vx0`` (m/s); both arrays of n."""
        return np.array([self.track.start_state(t, v) for t, v in zip(theta0, vx0)], dtype=float).reshape(-1, 7)

    def geometry(self, surface: SurfaceMap) -> TrackGeometry:
        """Centre line, both edges and the surface zones, for :func:`admpcc.plots.draw_track`."""
        e = self._export
        centre = np.column_stack([e["x"], e["y"]])
        normal = np.column_stack([-e["dy"], e["dx"]]) / np.hypot(e["dx"], e["dy"])[:, None]
        w_left, w_right = (e["w_left"], e["w_right"]) if self.half_width is None else (self.half_width,) * 2
        left = centre + normal * np.asarray(w_left)[..., None]
        right = centre - normal * np.asarray(w_right)[..., None]
        return TrackGeometry(centre, left, right, self.length, surface.default_mu, list(surface.zones))


def load_course(spec: str | os.PathLike | Track, scale: float, half_width: float | None, where: str) -> Course:
    """The :class:`Course` of a track name, CSV path or :class:`admpcc.Track` (``scale`` applies
    to names and paths); an unknown track or a bad CSV is a ``ValueError`` naming ``where``."""
    if isinstance(spec, Track):
        return Course(spec, half_width)
    try:
        track = Track.from_csv(resolve_track(spec), scale)
    except (TrackNotFoundError, ValueError, OSError) as exc:
        raise ValueError(f"{where}: {exc}") from None
    return Course(track, half_width)


def make_surface(spec: float | SurfaceMap, course: Course, where: str) -> SurfaceMap:
    """A :class:`admpcc.SurfaceMap` for ``course``: the one given, or one peak friction
    everywhere; a zone that ends beyond the lap is a ``ValueError`` naming ``where``."""
    surface = spec if isinstance(spec, SurfaceMap) else SurfaceMap(float(spec), [])
    for start, end, _ in surface.zones:
        if end > course.length:
            raise ValueError(f"{where}: surface zone [{start:g}, {end:g}) m ends beyond the track length "
                             f"{course.length:.3f} m")
    return surface
