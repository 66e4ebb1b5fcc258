"""PaIML's features (paper §III-C, SPEC §7): one function, used to make labels, to train and online.

``[mu_r, mu_f, vx, vy, theta]``: the rear and front tyre-friction utilisation (lateral force over
axle load, SPEC §1) at the current state under the ``eta`` the controller believes (``eta_gt``
for Diff-MPCC, the MHE's estimate for AD-MPCC), the body-frame velocities (m/s) and the progress
along the lap (m). The authors' code used the nominal ``eta`` in both controllers and swapped
``D_f`` and ``D_r`` between training and use; here the order is that of this tuple everywhere.
"""

from __future__ import annotations

import numpy as np

from ..model import tyre_friction

PAPER_FEATURES = ("mu_r", "mu_f", "vx", "vy", "theta")
"""Names of the paper's features, in the order of :func:`paper_features`."""


def paper_features(x, theta: float, eta, params=None) -> np.ndarray:
    """The paper's features of state ``x`` at progress ``theta`` under road ``eta``."""
    mu_f, mu_r = tyre_friction(x, eta, params)
    return np.array([mu_r, mu_f, float(x[3]), float(x[4]), float(theta)])

FEATURE_SETS = {"paper": PAPER_FEATURES}
"""The feature sets a model may name in its sidecar, by name."""
