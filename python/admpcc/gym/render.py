"""``render_mode="rgb_array"``: the track as :func:`admpcc.plots.draw_track` draws it, and the cars.

The track is drawn once per course and surface (matplotlib's Agg canvas, no pyplot); each frame
restores that background and draws only the cars (an arrow along each car's heading, red once it
has crashed) and a caption, so a frame costs a few milliseconds rather than a full redraw.
"""

from __future__ import annotations

import numpy as np

from .._sim import SurfaceMap
from ..plots import draw_track
from .course import Course

__all__ = ["Renderer"]

ARROW_M = 6.0
"""Length of a car's arrow, m."""


class Renderer:
    """Frames (height, width, 3) ``uint8`` of cars on a course; ``size`` is (width, height) px."""

    def __init__(self, size: tuple[int, int]):
        self.size = size
        self._course, self._key = None, None

    def _setup(self, course: Course, surface: SurfaceMap, n: int) -> None:
        # Matplotlib only for an environment that renders.
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        width, height = self.size
        fig = Figure(figsize=(width / 100, height / 100), dpi=100)
        canvas = FigureCanvasAgg(fig)
        ax = fig.add_axes((0.08, 0.08, 0.9, 0.86))
        draw_track(ax, course.geometry(surface))
        zeros = np.zeros(n)
        self._cars = ax.quiver(zeros, zeros, zeros + 1.0, zeros, angles="xy", scale_units="xy", scale=1.0 / ARROW_M,
                               width=0.006, color="tab:red", animated=True, zorder=6)
        self._caption = ax.set_title("", fontsize=9, animated=True)
        canvas.draw()
        self._background = canvas.copy_from_bbox(fig.bbox)
        self._fig, self._canvas, self._ax = fig, canvas, ax

    def frame(self, course: Course, surface: SurfaceMap, states: np.ndarray, crashed: np.ndarray,
              caption: str) -> np.ndarray:
        """The picture of cars in ``states`` (N, 7), those in ``crashed`` (N,) in dark red."""
        key = (tuple(surface.zones), surface.default_mu, len(states))
        if course is not self._course or key != self._key:
            self._setup(course, surface, len(states))
            self._course, self._key = course, key
        phi = states[:, 2]
        self._cars.set_offsets(states[:, :2])
        self._cars.set_UVC(np.cos(phi), np.sin(phi))
        self._cars.set_color(np.where(np.asarray(crashed)[:, None], (0.45, 0.0, 0.0, 1.0), (0.9, 0.1, 0.1, 1.0)))
        self._caption.set_text(caption)
        self._canvas.restore_region(self._background)
        self._ax.draw_artist(self._cars)
        self._ax.draw_artist(self._caption)
        self._canvas.blit(self._fig.bbox)
        return np.asarray(self._canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        """Drops the figure; the next frame draws the track again."""
        self._course, self._key = None, None
        self._fig = self._canvas = self._ax = self._cars = self._caption = self._background = None
