#!/usr/bin/env python3
"""Build a closed race-track centre line from a segment description.

Usage::

    python tracks/generate.py tracks/kart.toml            # writes tracks/kart.csv
    python tracks/generate.py tracks/kart.toml --check    # fails if the CSV is stale

The description is a TOML file (see ``kart.toml`` for a commented example)::

    name = "kart"
    spacing_m = 2.5          # target distance between neighbouring CSV points
    width_right_m = 4.0      # constant distance centre line -> right edge
    width_left_m = 4.0       # constant distance centre line -> left edge

    [[segment]]
    type = "straight"
    length_m = 120.0         # or "close", see below

    [[segment]]
    type = "curve"
    radius_m = 12.0
    angle_deg = 180.0
    turn = "left"            # or "right"
    spiral_m = 8.0           # optional clothoid entry and exit, default 0
    label = "hairpin 1"      # optional, printed in the segment table

A description may set ``min_radius_m`` (default :data:`MIN_RADIUS_M`) to allow tighter curves:
a test track of corners below the car's turning radius.  A curve tighter than the track is wide
folds the drawn inner edge; that is refused unless ``min_radius_m`` is set below the widths
(the simulator measures the offset from the centre line, so such a corner is a corridor the
car must take on a wider line).

The centre line starts at the origin heading along +x and is the concatenation of the segments.
A curve with ``spiral_m = s`` ramps its curvature linearly from 0 to ``1/radius_m`` over ``s``
metres, holds it, and ramps back to 0 over the last ``s`` metres; its constant part is shortened
so that the curve still turns by exactly ``angle_deg``.  The spirals keep the curvature
continuous, which a periodic cubic spline through the points then reproduces without ringing.

Closure is exact by construction: the signed curve angles must add up to +-360 degrees, and
exactly two straights say ``length_m = "close"``; their lengths are solved from the 2x2 linear
system that brings the end point back onto the start point (the headings of the two must not be
parallel).  The script then checks the result (closure, minimum radius, no self-intersection,
enough clearance between different stretches for the track edges not to overlap) and writes the
TUM FTM racetrack CSV ``x_m,y_m,w_tr_right_m,w_tr_left_m`` with points equally spaced in arc
length; the loop is closed implicitly (the first point is not repeated at the end).
"""

from __future__ import annotations

import argparse
import math
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: The project's car (wheelbase 2.39 m, |delta| <= 0.4189 rad) turns on a radius of 5.4 m at full
#: lock; 8 m leaves room for the slip angles a fast car needs.
MIN_RADIUS_M = 8.0
#: Grass between the edges of two different stretches of the track, so that a car leaving one
#: stretch is a crash and not a shortcut onto another.
MIN_GAP_M = 3.0
#: Gauss-Legendre nodes per piece: cos and sin of a quadratic heading are smooth, and 24 nodes
#: integrate them to rounding error even over a full turn.
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(24)

CSV_HEADER = "# x_m,y_m,w_tr_right_m,w_tr_left_m"


class DesignError(ValueError):
    """The segment description is invalid or yields an unusable track."""


@dataclass(frozen=True)
class Piece:
    """A stretch whose curvature changes linearly from ``k0`` to ``k1`` over ``length`` metres."""

    length: float
    k0: float
    k1: float
    label: str

    def heading(self, psi0: float, t: np.ndarray) -> np.ndarray:
        return psi0 + self.k0 * t + (self.k1 - self.k0) * t**2 / (2.0 * self.length)

    def displacement(self, psi0: float, t: np.ndarray) -> np.ndarray:
        """Position change after ``t`` metres (array), starting with heading ``psi0``."""
        t = np.asarray(t, dtype=float)
        nodes = 0.5 * (_GAUSS_X + 1.0) * t[..., None]
        psi = self.heading(psi0, nodes)
        half_t = 0.5 * t[..., None]
        return np.stack(
            [(half_t * _GAUSS_W * np.cos(psi)).sum(-1), (half_t * _GAUSS_W * np.sin(psi)).sum(-1)],
            axis=-1,
        )


def _number(seg: dict, key: str, where: str, positive: bool = True) -> float:
    value = seg.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise DesignError(f"{where}: {key}: must be a number, got {value!r}")
    if positive and not value > 0:
        raise DesignError(f"{where}: {key}: must be > 0, got {value!r}")
    return float(value)


def _curve_pieces(seg: dict, where: str, min_radius: float = MIN_RADIUS_M) -> list[Piece]:
    unknown = set(seg) - {"type", "radius_m", "angle_deg", "turn", "spiral_m", "label"}
    if unknown:
        raise DesignError(f"{where}: unknown key(s) {sorted(unknown)}")
    radius = _number(seg, "radius_m", where)
    angle = math.radians(_number(seg, "angle_deg", where))
    spiral = _number(seg, "spiral_m", where, positive=False) if "spiral_m" in seg else 0.0
    if seg.get("turn") not in ("left", "right"):
        raise DesignError(f"{where}: turn: must be 'left' or 'right', got {seg.get('turn')!r}")
    if radius < min_radius:
        raise DesignError(f"{where}: radius_m: {radius} is below the minimum {min_radius} m")
    k = (1.0 if seg["turn"] == "left" else -1.0) / radius
    constant = angle * radius - spiral
    if spiral < 0 or constant < 0:
        raise DesignError(
            f"{where}: spiral_m: must lie in [0, {angle * radius:.2f}] for this angle and radius"
        )
    label = seg.get("label", where)
    pieces = [Piece(spiral, 0.0, k, label)] if spiral > 0 else []
    if constant > 0:
        pieces.append(Piece(constant, k, k, label))
    if spiral > 0:
        pieces.append(Piece(spiral, k, 0.0, label))
    return pieces


def build_pieces(design: dict) -> list[Piece]:
    """Turn the ``[[segment]]`` list into pieces, solving the two closing straights."""
    segments = design.get("segment")
    if not isinstance(segments, list) or not segments:
        raise DesignError("the description needs a [[segment]] list")
    min_radius = _min_radius(design)
    pieces: list[Piece | None] = []
    closing: list[tuple[int, float, str]] = []  # (index into pieces, heading, label)
    psi = 0.0
    for i, seg in enumerate(segments):
        if not isinstance(seg, dict):
            raise DesignError(f"segment[{i}]: must be a table, got {seg!r}")
        where = f"segment[{i}]" + (f" ({seg['label']})" if "label" in seg else "")
        kind = seg.get("type")
        if kind == "straight":
            unknown = set(seg) - {"type", "length_m", "label"}
            if unknown:
                raise DesignError(f"{where}: unknown key(s) {sorted(unknown)}")
            if seg.get("length_m") == "close":
                closing.append((len(pieces), psi, seg.get("label", where)))
                pieces.append(None)
            else:
                length = _number(seg, "length_m", where)
                pieces.append(Piece(length, 0.0, 0.0, seg.get("label", where)))
        elif kind == "curve":
            for piece in _curve_pieces(seg, where, min_radius):
                pieces.append(piece)
                psi = float(piece.heading(psi, np.array(piece.length)))
        else:
            raise DesignError(f"{where}: type: must be 'straight' or 'curve', got {kind!r}")
    if abs(abs(psi) - 2.0 * math.pi) > 1e-9:
        raise DesignError(f"the curves turn by {math.degrees(psi):.6f} deg in total, need +-360")
    if len(closing) != 2:
        raise DesignError(
            f'exactly two straights must have length_m = "close", found {len(closing)}'
        )

    # Straights do not turn, so skipping the unknown ones leaves every other heading right, and
    # their lengths enter the end point linearly: two non-parallel ones can span any gap.
    gap = -_walk(pieces)[-1][0]
    dirs = np.array([[math.cos(h), math.sin(h)] for _, h, _ in closing]).T
    if abs(np.linalg.det(dirs)) < 1e-6:
        raise DesignError('the two "close" straights are parallel; they cannot close the loop')
    for (index, _, label), length in zip(closing, np.linalg.solve(dirs, gap)):
        if length < 1.0:
            raise DesignError(
                f"{label}: the closing straight would need {length:.2f} m; "
                "change the length of the other segments"
            )
        pieces[index] = Piece(float(length), 0.0, 0.0, label)
    return pieces  # type: ignore[return-value]


def _min_radius(design: dict) -> float:
    """The description's ``min_radius_m`` (> 0), default :data:`MIN_RADIUS_M`."""
    if "min_radius_m" not in design:
        return MIN_RADIUS_M
    return _number(design, "min_radius_m", "min_radius_m")


def _walk(pieces: list[Piece | None]) -> list[tuple[np.ndarray, float]]:
    """Start pose (position, heading) of every piece, plus the end pose; None pieces are skipped."""
    poses = [(np.zeros(2), 0.0)]
    for piece in pieces:
        pos, psi = poses[-1]
        if piece is not None:
            end = np.array(piece.length)
            pos, psi = pos + piece.displacement(psi, end), float(piece.heading(psi, end))
        poses.append((pos, psi))
    return poses


def sample(pieces: list[Piece], spacing: float) -> np.ndarray:
    """Points equally spaced in arc length (first at s = 0, last one step before the end)."""
    total = sum(p.length for p in pieces)
    n = max(int(round(total / spacing)), 3)
    s = np.arange(n) * (total / n)
    starts = np.cumsum([0.0] + [p.length for p in pieces])
    poses = _walk(pieces)
    xy = np.empty((n, 2))
    which = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(pieces) - 1)
    for i, piece in enumerate(pieces):
        mask = which == i
        if mask.any():
            pos, psi = poses[i]
            xy[mask] = pos + piece.displacement(psi, s[mask] - starts[i])
    return xy


def check(pieces: list[Piece], xy: np.ndarray, widths: tuple[float, float],
          min_radius: float = MIN_RADIUS_M) -> None:
    """Raise DesignError unless the loop is closed, simple, and keeps its stretches apart; a
    curve tighter than the widths is allowed only where ``min_radius`` is below them."""
    end_pos, end_psi = _walk(pieces)[-1]
    if np.hypot(*end_pos) > 1e-6 or abs(abs(end_psi) - 2.0 * math.pi) > 1e-9:
        raise DesignError(f"loop does not close: end point {end_pos}, heading {end_psi} rad")
    for piece in pieces:
        k = max(abs(piece.k0), abs(piece.k1))
        if k > 0 and 1.0 / k <= max(widths) and min_radius > max(widths):
            raise DesignError(f"{piece.label}: radius {1 / k:.2f} m folds the inner track edge")

    n = len(xy)
    a, b = xy, np.roll(xy, -1, axis=0)
    i, j = np.triu_indices(n, k=2)
    keep = ~((i == 0) & (j == n - 1))  # the closing chord touches the first one
    i, j = i[keep], j[keep]
    # Proper crossings only; touching or overlapping chords are caught by the clearance test.
    crosses = (_side(a[i], b[i], a[j]) * _side(a[i], b[i], b[j]) < 0) & (
        _side(a[j], b[j], a[i]) * _side(a[j], b[j], b[i]) < 0
    )
    if crosses.any():
        k = int(np.argmax(crosses))
        raise DesignError(f"centre line crosses itself near {a[i[k]]} and {a[j[k]]}")

    # Points far apart along the track must be far apart in the plane too, or two stretches share
    # tarmac.  Nearer than pi*need along the track, points of one curve may rightly be close (half
    # a turn of radius need/2, the tightest whose edges keep apart, is pi*need/2 long).
    need = widths[0] + widths[1] + MIN_GAP_M
    step = float(np.mean(np.linalg.norm(b - a, axis=1)))
    lag = int(math.ceil(math.pi * need / step))
    dist = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1)
    sep = np.abs(np.arange(n)[:, None] - np.arange(n)[None, :])
    close = (np.minimum(sep, n - sep) > lag) & (dist < need)
    if close.any():
        p, q = np.argwhere(close)[0]
        raise DesignError(
            f"stretches near {xy[p].round(1)} and {xy[q].round(1)} are {dist[p, q]:.1f} m apart, "
            f"need {need:.1f} m (both edges plus {MIN_GAP_M} m of grass)"
        )


def _side(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Which side of the line p->q the point r lies on: -1, +1, or 0 when within rounding."""
    cross = (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])
    # Points on a straight are collinear up to rounding noise, whose random sign would otherwise
    # report crossings between consecutive chords of a straight.
    return np.where(np.abs(cross) < 1e-9, 0.0, np.sign(cross))


def generate(description: Path) -> tuple[str, np.ndarray, tuple[float, float], list[Piece]]:
    """Read a description and return (name, points, (w_right, w_left), pieces), all checked."""
    with open(description, "rb") as f:
        design = tomllib.load(f)
    keys = {"name", "spacing_m", "width_right_m", "width_left_m", "min_radius_m", "segment"}
    unknown = set(design) - keys
    if unknown:
        raise DesignError(f"{description}: unknown key(s) {sorted(unknown)}")
    where = str(description)
    widths = (_number(design, "width_right_m", where), _number(design, "width_left_m", where))
    pieces = build_pieces(design)
    xy = sample(pieces, _number(design, "spacing_m", where))
    check(pieces, xy, widths, _min_radius(design))
    return str(design.get("name", description.stem)), xy, widths, pieces


def to_csv(xy: np.ndarray, widths: tuple[float, float]) -> str:
    # Adding 0.0 turns the -0.0 that rounding leaves into 0.0, so no "-0.0000" appears.
    rounded = np.round(xy, 4) + 0.0
    rows = [CSV_HEADER] + [
        f"{x:.4f},{y:.4f},{widths[0]:.3f},{widths[1]:.3f}" for x, y in rounded
    ]
    return "\n".join(rows) + "\n"


def segment_table(pieces: list[Piece]) -> str:
    """Where each labelled stretch starts and ends (metres along the centre line)."""
    lines, s = [], 0.0
    for piece in pieces:
        if lines and lines[-1][0] == piece.label:
            lines[-1][2] = s + piece.length
        else:
            lines.append([piece.label, s, s + piece.length])
        s += piece.length
    return "\n".join(f"{a:9.1f} {b:9.1f}  {label}" for label, a, b in lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("description", type=Path, help="segment description, e.g. tracks/kart.toml")
    parser.add_argument("--out", type=Path, help="CSV to write (default: beside the description)")
    parser.add_argument("--check", action="store_true", help="only verify that the CSV is current")
    args = parser.parse_args(argv)
    try:
        name, xy, widths, pieces = generate(args.description)
    except (DesignError, tomllib.TOMLDecodeError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    out = args.out or args.description.with_suffix(".csv")
    text = to_csv(xy, widths)
    length = sum(p.length for p in pieces)
    if args.check:
        current = out.read_text() if out.exists() else ""
        if current != text:
            print(f"{out} is out of date; run: python tracks/generate.py {args.description}")
            return 1
        print(f"{out} is up to date ({name}, {length:.1f} m)")
        return 0
    out.write_text(text)
    radius = min(1.0 / max(abs(p.k0), abs(p.k1)) for p in pieces if p.k0 or p.k1)
    print(f"{name}: {length:.2f} m, {len(xy)} points, min radius {radius:.1f} m -> {out}")
    print(segment_table(pieces))
    return 0


if __name__ == "__main__":
    sys.exit(main())
