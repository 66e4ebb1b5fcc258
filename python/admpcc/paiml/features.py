"""PaIML's features (paper §III-C, SPEC §7): one function per feature set, used to make labels,
to train and online.

``paper``: ``[mu_r, mu_f, vx, vy, theta]``: the rear and front tyre-friction utilisation (lateral
force over axle load, SPEC §1) at the current state under the ``eta`` the controller believes
(``eta_gt`` for Diff-MPCC, the MHE's estimate for AD-MPCC), the body-frame velocities (m/s) and
the progress along the lap (m). The authors' code used the nominal ``eta`` in both controllers and
swapped ``D_f`` and ``D_r`` between training and use; here the order is that of this tuple
everywhere. ``theta`` ties a model to the one track it was trained on: such a model's sidecar
keeps that track's :func:`track_identity`, and it is refused on any other (:mod:`.online`).

``preview``: what the car and the road ahead look like, the same on any track and wherever its lap
starts: the utilisations and velocities as above, the lateral offset from the centre line ``e_c``
(m, right positive) and the heading error ``dpsi`` (rad), the lateral acceleration the centre line
asks for at the speed of now, ``vx^2 kappa`` (m/s^2, signed, left positive), at the points the car
reaches in :data:`PREVIEW_TIMES_S` at that speed, and the distance along the centre line to the
next point tighter than :data:`CORNER_RADIUS_M` (m, at most :data:`CORNER_CAP_M`).
"""

from __future__ import annotations

import math

import numpy as np

from ..model import tyre_friction
from ..model.reference import contour_lag

PAPER_FEATURES = ("mu_r", "mu_f", "vx", "vy", "theta")
"""Names of the paper's features, in the order of :func:`paper_features`."""

PREVIEW_TIMES_S = (0.5, 1.0, 2.0)
"""Preview times of the ``preview`` set's curvature features, s."""
CORNER_RADIUS_M = 30.0
"""A corner, for the ``preview`` set's ``corner_m``: centre-line radius below this, m."""
CORNER_CAP_M = 150.0
"""``corner_m`` beyond this distance is this, m (nothing to brake for yet)."""
PREVIEW_FEATURES = ("mu_r", "mu_f", "vx", "vy", "e_c", "dpsi",
                    *(f"ay_{t:g}s" for t in PREVIEW_TIMES_S), "corner_m")
"""Names of the ``preview`` features, in the order of :meth:`RoadPreview.features`."""


TRACK_BOUND = frozenset({"paper"})
"""Feature sets whose values mean something on the training track only (they include ``theta``)."""

TRACK_POINTS = 64
"""Centre-line points that identify a track, at equal ``theta`` steps from its start."""
TRACK_TOLERANCE_M = 0.05
"""Two centre lines are one track where their lengths and points differ by less than this, m."""


def track_identity(ref) -> dict:
    """What ``theta`` means on the centre line ``ref``: its length (m) and :data:`TRACK_POINTS`
    points from its start (a rescaled, reversed or restarted lap has others)."""
    theta = np.arange(TRACK_POINTS) * ref.length / TRACK_POINTS
    x, y, *_ = ref.evaluate(theta)
    return {"length_m": round(float(ref.length), 3), "points": np.round(np.column_stack([x, y]), 3).tolist()}


def same_track(a: dict, b: dict) -> bool:
    """Whether two :func:`track_identity` are one track, within :data:`TRACK_TOLERANCE_M`."""
    pa, pb = np.asarray(a["points"], dtype=float), np.asarray(b["points"], dtype=float)
    return (abs(a["length_m"] - b["length_m"]) < TRACK_TOLERANCE_M and pa.shape == pb.shape
            and bool(np.all(np.abs(pa - pb) < TRACK_TOLERANCE_M)))


def paper_features(x, theta: float, eta, params=None) -> np.ndarray:
    """The paper's features of state ``x`` at progress ``theta`` under road ``eta``."""
    mu_f, mu_r = tyre_friction(x, eta, params)
    return np.array([mu_r, mu_f, float(x[3]), float(x[4]), float(theta)])


class RoadPreview:
    """The ``preview`` features on the centre line ``ref`` (a :class:`admpcc.model.ReferencePath`),
    its curvature and corner distances computed once."""

    def __init__(self, ref):
        self.ref = ref
        self.kappa = ref.dx * ref.ddy - ref.dy * ref.ddx
        tight = np.abs(self.kappa) > 1.0 / CORNER_RADIUS_M
        s = np.concatenate([ref.theta, ref.theta + ref.length])  # two laps: the next corner may be past the line
        nxt = np.minimum.accumulate(np.where(np.tile(tight, 2), s, np.inf)[::-1])[::-1]
        self.corner = np.minimum(nxt[: ref.theta.size] - ref.theta, CORNER_CAP_M)

    def features(self, x, theta: float, eta, params=None) -> np.ndarray:
        """The ``preview`` features of state ``x`` at progress ``theta`` under road ``eta``."""
        x = np.asarray(x, dtype=float)
        mu_f, mu_r = tyre_friction(x, eta, params)
        xc, yc, cphi, sphi, _, _ = self.ref.evaluate(np.array([theta]))
        e_c, _ = contour_lag(x[0], x[1], xc[0], yc[0], cphi[0], sphi[0])
        dpsi = math.remainder(x[2] - math.atan2(sphi[0], cphi[0]), 2.0 * math.pi)
        vx = float(x[3])
        ahead = theta + max(vx, 0.0) * np.asarray(PREVIEW_TIMES_S)
        ay = vx * vx * self.ref.sample(self.kappa, ahead)
        corner = float(self.ref.sample(self.corner, np.array([theta]))[0])
        return np.array([mu_r, mu_f, vx, float(x[4]), float(e_c), dpsi, *ay, corner])


def feature_function(feature_set: str, ref=None):
    """``f(x, theta, eta, params)`` of ``feature_set``; ``ref``: the track's centre line, which
    the ``preview`` set needs."""
    if feature_set == "paper":
        return paper_features
    if feature_set == "preview":
        if ref is None:
            raise ValueError("the preview features need the track's centre line")
        return RoadPreview(ref).features
    raise ValueError(f"unknown feature set {feature_set!r} (known: {', '.join(FEATURE_SETS)})")


FEATURE_SETS = {"paper": PAPER_FEATURES, "preview": PREVIEW_FEATURES}
"""The feature sets a model may name in its sidecar, by name."""
