"""Figures of race logs and of label sets (PNG, matplotlib's Agg canvas, no pyplot).

Every function takes decoded logs (:class:`admpcc.runlog.RaceLog`); the ones that take ``runs``
(a list of ``(label, log)``) overlay several races, which is how ``admpcc report`` draws the
paper's Figs. 3-8 and how :func:`race_plots` draws a single race. Surface zones are shaded with
the same colours as in Foxglove (:func:`admpcc.runlog.mu_colour`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from .controllers.oracle import SurfaceEta
from .grip import GripMap
from .outcome import ending, outcome
from .runlog import RaceLog, TrackGeometry, mu_colour

#: Pacejka parameters of the paper's parameter figures: (column of eta, panel title).
ETA_PANELS = (("Bf", "front stiffness B_f"), ("Df", "front peak D_f"),
              ("Br", "rear stiffness B_r"), ("Dr", "rear peak D_r"))
Q_PANELS = (("q_c", "contouring weight q_c"), ("q_l", "lag weight q_l"), ("q_v", "progress weight q_v"))


def race_plots(log: RaceLog, out_dir) -> list[Path]:
    """The figures of one race in ``out_dir``: trajectory, speed, eta, q and compute time."""
    out = Path(out_dir)
    runs = [(log.metadata.get("controller", log.path.parent.name), log)]
    figures = [trajectory_png(log, out / "trajectory.png"), speed_png(runs, out / "speed.png"),
               eta_png(runs, out / "eta.png"), q_png(runs, out / "q.png"),
               compute_png(runs, out / "compute.png")]
    return figures + ([grip_png(log, out / "grip.png")] if log.grip else [])


def _figure(width: float, height: float):
    # A bare Figure: no global backend switch, no GUI, safe under tests and in threads.

    return Figure(figsize=(width, height), dpi=110, layout="constrained")


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def _title(log: RaceLog) -> str:
    m, s = log.metadata, log.summary
    head = f"{m.get('controller', '?')} on {m.get('scenario', '?')} ({m.get('track', '?')} x{m.get('scale', '?')})"
    if s is None:
        return f"{head}: unfinished log, {log.n_steps} steps"
    if outcome(s) in ("crashed", "spun"):
        return f"{head}: {ending(s)}"
    if s["avg_lap_time_s"] is None:
        return f"{head}: no lap completed in {s['steps']} steps"
    return f"{head}: mean lap {s['avg_lap_time_s']:.2f} s, mean vx {s['avg_vx_mps']:.2f} m/s"


def _crash_index(log: RaceLog) -> int | None:
    crashed = log.steps.get("progress.crashed", np.zeros(0, dtype=bool)).astype(bool)
    return int(np.argmax(crashed)) if crashed.any() else None


def _mu_along(geom: TrackGeometry, s: np.ndarray) -> np.ndarray:
    """Peak friction at arc lengths ``s`` (metres into the lap)."""
    return SurfaceEta(geom.default_mu, geom.zones).mu(s)


def _pastel(mu: float, strength: float = 0.45) -> tuple[float, float, float]:
    """The Foxglove tarmac colour of ``mu`` mixed with white, so lines drawn on it stand out."""
    return tuple(1.0 - strength * (1.0 - c) for c in mu_colour(mu)[:3])


def draw_track(ax, geom: TrackGeometry) -> None:
    """Tarmac shaded by ``mu``, both edges, the dashed centre line and the start line."""

    left, right, centre = geom.left, geom.right, geom.centre
    steps = np.linalg.norm(np.roll(centre, -1, axis=0) - centre, axis=1)
    mu = _mu_along(geom, np.cumsum(steps) - steps / 2)
    quads = np.stack([left, np.roll(left, -1, 0), np.roll(right, -1, 0), right], axis=1)
    # Opaque pastel rather than alpha: overlapping quad edges would draw darker seams.
    colours = [_pastel(m) for m in mu]
    ax.add_collection(PolyCollection(quads, facecolors=colours, edgecolors=colours, linewidths=0.4))
    for edge in (left, right):
        loop = np.vstack([edge, edge[:1]])
        ax.plot(loop[:, 0], loop[:, 1], color="black", lw=0.8)
    loop = np.vstack([centre, centre[:1]])
    ax.plot(loop[:, 0], loop[:, 1], color="0.4", lw=0.5, ls="--")
    ax.plot([left[0, 0], right[0, 0]], [left[0, 1], right[0, 1]], color="tab:green", lw=2.5)
    s = np.cumsum(steps)
    for start, end, zone_mu in geom.zones:
        mid = min(int(np.searchsorted(s, (start + end) / 2)), len(centre) - 1)
        ax.annotate(f"mu {zone_mu:.2f}", right[mid], xytext=(right[mid] - centre[mid]) * 2.5 + right[mid],
                    fontsize=8, color="navy", ha="center", va="center",
                    bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.8})
    swatches = [Patch(color=_pastel(m), label=f"mu {m:.2f}")
                for m in sorted({geom.default_mu, *(z[2] for z in geom.zones)}, reverse=True)]
    ax.add_artist(ax.legend(handles=swatches, loc="lower left", fontsize=8, title="surface"))
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")


def _mark_crash(ax, log: RaceLog, colour="red", label=True) -> None:
    i = _crash_index(log)
    if i is None:
        return
    x, y = log.steps["state.X"][i], log.steps["state.Y"][i]
    ax.plot(x, y, marker="X", ms=14, color=colour, mec="black", zorder=5)
    if label:
        ax.annotate(f"crash at {log.steps['progress.progress'][i]:.0f} m", (x, y), xytext=(8, 8),
                    textcoords="offset points", fontsize=9, color="darkred", weight="bold")


def trajectory_png(log: RaceLog, path) -> Path:
    """The driven line on the track, coloured by ``vx``; the crash point marked."""

    fig = _figure(8, 7.5)
    ax = fig.add_subplot()
    if log.track is not None:
        draw_track(ax, log.track)
    if log.n_steps >= 2:
        xy = np.column_stack([log.steps["state.X"], log.steps["state.Y"]])
        vx = log.steps["state.vx"]
        lines = LineCollection(np.stack([xy[:-1], xy[1:]], axis=1), array=(vx[:-1] + vx[1:]) / 2,
                               cmap="plasma", linewidths=2.0, zorder=4)
        ax.add_collection(lines)
        fig.colorbar(lines, ax=ax, shrink=0.7, label="vx [m/s]")
        _mark_crash(ax, log)
    ax.autoscale_view()
    ax.set_title(_title(log))
    return _save(fig, path)


def trajectories_png(runs, path, title: str = "") -> Path:
    """Several races' lines on one track (the first log's), one colour each (paper Figs. 3, 6)."""
    fig = _figure(9, 8)
    ax = fig.add_subplot()
    geom = next((log.track for _, log in runs if log.track is not None), None)
    if geom is not None:
        draw_track(ax, geom)
    for k, (label, log) in enumerate(runs):
        colour = f"C{k}"
        if log.n_steps:
            ax.plot(log.steps["state.X"], log.steps["state.Y"], color=colour, lw=1.4, label=label, zorder=4)
            _mark_crash(ax, log, colour, label=False)
    ax.legend(loc="upper right", fontsize=9, title="controller (X = crash)")
    ax.autoscale_view()
    ax.set_title(title or "trajectories")
    return _save(fig, path)


def _shade_zones(ax, runs) -> None:
    """Vertical bands where each lap crosses a surface zone, on a progress axis."""
    geom = next((log.track for _, log in runs if log.track is not None), None)
    ends = [log.steps["progress.progress"].max() for _, log in runs if log.n_steps]
    if geom is None or not ends:
        return
    first = min(log.steps["progress.progress"].min() for _, log in runs if log.n_steps)
    for lap in range(int(first // geom.length), int(max(ends) // geom.length) + 1):
        for start, end, mu in geom.zones:
            a, b = lap * geom.length + start, lap * geom.length + end
            if b < first or a > max(ends):
                continue
            ax.axvspan(a, b, color=_pastel(mu), lw=0)
            ax.text((a + b) / 2, 1.0, f"mu {mu:.2f}", transform=ax.get_xaxis_transform(),
                    ha="center", va="bottom", fontsize=8)


def speed_png(runs, path, title: str = "") -> Path:
    """``vx`` against progress, slippery zones shaded (paper Figs. 4, 7)."""
    fig = _figure(10, 4.5)
    ax = fig.add_subplot()
    _shade_zones(ax, runs)
    for k, (label, log) in enumerate(runs):
        if not log.n_steps:
            continue
        s, vx = log.steps["progress.progress"], log.steps["state.vx"]
        ax.plot(s, vx, color=f"C{k}", lw=1.2, label=label)
        i = _crash_index(log)
        if i is not None:
            ax.plot(s[i], vx[i], marker="X", ms=11, color=f"C{k}", mec="black")
    ax.set_xlabel("progress [m]")
    ax.set_ylabel("vx [m/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=9)
    ax.set_title(title or (_title(runs[0][1]) if len(runs) == 1 else "longitudinal speed"), pad=14)
    return _save(fig, path)


def _panels(runs, path, panels, prefix: str, truth_prefix: str | None, title: str) -> Path:
    """One panel per logged column ``prefix + name``, each run a colour; truth dashed if logged."""
    cols = 2 if len(panels) > 3 else 1
    rows = -(-len(panels) // cols)
    fig = _figure(10, 2.3 * rows + 0.6)
    axes = fig.subplots(rows, cols, sharex=True, squeeze=False).ravel()
    for ax, (name, caption) in zip(axes, panels):
        for k, (label, log) in enumerate(runs):
            if not log.n_steps:
                continue
            t = log.steps["time"]
            ax.plot(t, log.steps[prefix + name], color=f"C{k}", lw=1.3, label=f"{label} (used)" if truth_prefix else label)
            if truth_prefix:  # on top and dark: a controller that knows the truth hides it otherwise
                ax.plot(t, log.steps[truth_prefix + name], color="0.1" if len(runs) == 1 else f"C{k}",
                        lw=1.4, ls=":", label=f"{label} (true)", zorder=3)
        ax.set_title(caption, fontsize=10)
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    for ax in axes[-cols:]:
        ax.set_xlabel("time [s]")
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    return _save(fig, path)


def eta_png(runs, path, title: str = "") -> Path:
    """Pacejka B and D, front and rear: what each controller used against the plant's (Figs. 5, 8)."""
    return _panels(runs, path, ETA_PANELS, "eta.used.", "eta.true.",
                   title or "Pacejka parameters: used (solid) and true (dotted)")


def q_png(runs, path, title: str = "") -> Path:
    """The MPCC weights ``q`` over time."""
    return _panels(runs, path, Q_PANELS, "q.", None, title or "MPCC weights q")


def compute_png(runs, path, title: str = "") -> Path:
    """Histogram of the controller's compute time per step, against the control period."""
    fig = _figure(8, 4.5)
    ax = fig.add_subplot()
    period_ms = None
    for k, (label, log) in enumerate(runs):
        if not log.n_steps:
            continue
        ms = log.steps["timing.total"]
        ax.hist(ms, bins=60, histtype="stepfilled" if len(runs) == 1 else "step", color=f"C{k}", alpha=0.8,
                label=f"{label}: mean {np.mean(ms):.1f}, median {np.median(ms):.1f}, "
                      f"p99 {np.percentile(ms, 99):.1f}, max {np.max(ms):.1f} ms")
        period_ms = 1e3 * float(log.metadata.get("dt", "nan"))
    if period_ms is not None and np.isfinite(period_ms):
        ax.axvline(period_ms, color="black", ls="--", lw=1.2, label=f"control period {period_ms:.0f} ms")
    ax.set_xlabel("compute time per control step [ms]")
    ax.set_ylabel("steps")
    ax.set_yscale("log")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title or (_title(runs[0][1]) if len(runs) == 1 else "compute time per step"))
    return _save(fig, path)


def labels_png(rows: list[dict], path, title: str = "") -> Path:
    """Diff-MPCC labels: each weight of the best ``q`` over ``theta``, a colour per friction;
    labels that failed their validation (:mod:`admpcc.labels.task`) hollow."""
    mus = sorted({r["mu"] for r in rows})
    fig = _figure(10, 7.5)
    axes = fig.subplots(3, 1, sharex=True)
    cmap = __import__("matplotlib").colormaps["viridis"]
    for ax, (name, caption) in zip(axes, Q_PANELS):
        key = "q_" + name[2:]
        for k, mu in enumerate(mus):
            colour = cmap(k / max(1, len(mus) - 1))
            for valid, face in ((True, colour), (False, "none")):
                pts = [(r["theta"], r[key]) for r in rows if r["mu"] == mu and r["status"] == "ok" and bool(r["valid"]) == valid]
                if pts:
                    th, q = zip(*pts)
                    ax.scatter(th, q, s=7, facecolors=face, edgecolors=colour, lw=0.6,
                               label=f"mu {mu:g}" if valid else None)
        ax.set_yscale("log")
        ax.set_title(caption, fontsize=10)
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=len(mus), loc="upper center", bbox_to_anchor=(0.5, 1.35))
    axes[-1].set_xlabel("theta [m]")
    fig.suptitle(title)
    return _save(fig, path)


def grip_png(log: RaceLog, path) -> Path:
    """The friction map over the lap (:mod:`admpcc.grip`) at the end of each logged lap: its
    cells' means (dots) and the cautious value the controller plans with (line), the grip verified
    by the last map (red steps; the floor where none is), against the true surface (grey)."""

    fig = _figure(9, 4)
    ax = fig.add_subplot()
    maps = [(t, GripMap.from_dict(d)) for t, d in log.grip]
    s = np.linspace(0.0, maps[-1][1].length, 2000, endpoint=False)
    if log.track is not None:
        ax.plot(s, _mu_along(log.track, s), color="0.5", lw=3, alpha=0.6, label="true surface")
    for k, (t, m) in enumerate(maps):
        colour = matplotlib_colour(k, len(maps))
        centres = (np.arange(m.cells) + 0.5) * m.settings.cell_m
        ax.plot(centres, m.mean, ".", ms=3, color=colour)
        cautious = m.cautious(s)
        ax.plot(s, np.where(np.isfinite(cautious), cautious, np.nan), lw=1, color=colour,
                label=f"after {t:.0f} s ({m.samples} samples)" if k in (0, len(maps) - 1) else None)
    last = maps[-1][1]
    ax.plot(s, last.known(s), color="tab:red", lw=1, drawstyle="steps-post",
            label=f"verified (floor {last.settings.mu_floor:g})")
    ax.set_xlabel("theta [m]")
    ax.set_ylabel("peak friction")
    ax.set_title(f"{_title(log)}\nfriction map: cell means (dots), cautious value (lines), verified (red)",
                 fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def matplotlib_colour(k: int, n: int):
    """Colour ``k`` of ``n`` from light to dark blue: the later the map, the darker."""

    return colormaps["Blues"](0.35 + 0.65 * (k + 1) / max(n, 1))
