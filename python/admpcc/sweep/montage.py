"""The sweep's montage: one small panel per track with each solver's driven line, crashes marked."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..outcome import ending, outcome
from ..plots import draw_track

PANEL_IN = 3.4
"""Width and height of one panel, inches."""
MAX_COLUMNS = 5
"""Panels per row."""


def _panel_title(track: str, runs: list[tuple[str, object, dict | None]]) -> str:
    parts = []
    for solver, _, s in runs:
        if s is None or "error" in s:
            parts.append(f"{solver}: did not run")
        elif outcome(s) in ("crashed", "spun"):
            parts.append(f"{solver}: {ending(s)}")
        elif s["avg_lap_time_s"] is not None:
            parts.append(f"{solver}: {s['avg_lap_time_s']:.1f} s")
        else:
            parts.append(f"{solver}: no lap")
    return f"{track}\n" + ", ".join(parts)


def montage_png(panels: dict[str, list[tuple[str, object, dict | None]]], path, title: str = "") -> Path:
    """Draw ``panels`` (track -> ``[(solver, RaceLog or None, summary or None)]``) to ``path``.

    Each panel shows the track (:func:`admpcc.plots.draw_track`, from the first log that has it)
    and every solver's line in its own colour, a cross where it crashed; the title gives each
    solver's mean lap time or crash point.
    """


    if not panels:
        raise ValueError("montage: no races to draw")
    n = len(panels)
    cols = min(MAX_COLUMNS, n)
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(PANEL_IN * cols, PANEL_IN * rows + 0.6), dpi=100, layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    solvers = list(dict.fromkeys(solver for runs in panels.values() for solver, _, _ in runs))
    colour = {s: f"C{i}" for i, s in enumerate(solvers)}
    for ax, (track, runs) in zip(axes.flat, panels.items()):
        geom = next((log.track for _, log, _ in runs if log is not None and log.track is not None), None)
        if geom is not None:
            draw_track(ax, geom)
            # The surface swatches are too big for a small panel; draw_track adds them both as the
            # axes' legend and as an artist, so both references go.
            legend = ax.get_legend()
            if legend is not None:
                legend.remove()
                ax.legend_ = None
        for solver, log, _ in runs:
            if log is None or not log.n_steps:
                continue
            x, y = log.steps["state.X"], log.steps["state.Y"]
            ax.plot(x, y, color=colour[solver], lw=1.0, zorder=4)
            crashed = np.asarray(log.steps.get("progress.crashed", np.zeros(0)), dtype=bool)
            if crashed.any():
                i = int(np.argmax(crashed))
                ax.plot(x[i], y[i], marker="X", ms=10, color=colour[solver], mec="black", zorder=5)
        ax.set_title(_panel_title(track, runs), fontsize=8)
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_xlabel("")
        ax.set_ylabel("")
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    handles = [Line2D([], [], color=colour[s], lw=1.5, label=s) for s in solvers]
    handles.append(Line2D([], [], color="0.3", marker="X", ls="", mec="black", label="crash"))
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=9)
    if title:
        fig.suptitle(title, fontsize=11)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path
