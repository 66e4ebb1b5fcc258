"""The constants of SPEC that several parts of admpcc share, each written once here.

Names from the paper, used across the package:

* ``dt``: the control period (s); ``T_h``: the MPCC's horizon (stages of ``dt``);
* ``eta = [Dr, Cr, Br, Df, Cf, Bf, Ca]``: the road-surface (Pacejka) parameters,
  ``eta_gt = eta(1.2)`` the nominal road the paper's MPCC assumes;
* ``q = (q_c, q_l, q_v)``: the MPCC's contouring, lag and progress weights, ``Q`` the box the
  Diff-MPCC keeps them in;
* ``H``: the closed-loop horizon (steps of ``dt``) of the Diff-MPCC's performance cost ``l``;
* ``(T, c, sigma)``: the MHE's window (samples), forgetting factor and prior weight.
"""

from __future__ import annotations

from . import _sim

DT = 0.05
"""Control period, s (SPEC §1)."""

T_H = 20
"""MPCC horizon, stages (SPEC §3)."""

M_MPCC = 3
"""RK4 sub-steps per period in the MPCC's model: the smallest count whose discrete model is
stable over ``vx in [2, 50] m/s``, ``mu in [0.5, 1.3]`` (:mod:`admpcc.model.twin` shows it)."""

MU_GT = 1.2
"""Peak friction of the nominal road."""

ETA_GT = _sim.eta_from_mu(MU_GT)
"""``eta_gt = eta(1.2)``, the nominal road's ``eta`` (SPEC §1)."""

Q0 = (1.0, 1000.0, 250.0)
"""Default MPCC weights ``(q_c, q_l, q_v)`` (SPEC §3), the start ``Q0`` of Algorithm 1."""

Q_LOW = (0.01, 10.0, 10.0)
Q_HIGH = (100.0, 1e4, 2000.0)
"""The box ``Q = [Q_LOW, Q_HIGH]`` of the weights (SPEC §5: strictly positive lower bounds),
wide around ``Q0``."""

H = 100
"""Closed-loop horizon of the Diff-MPCC's performance cost, steps (SPEC §5)."""

ITERS = 10
"""Rollouts of Algorithm 1 per label (SPEC §7)."""

TREES, DEPTH, LEARNING_RATE = 100, 6, 0.3
"""PaIML's boosters (SPEC §7): the paper's 100 trees of depth 6; XGBoost's default learning rate."""

W_CONTOUR, W_LAG, W_PROGRESS = 0.01, 1.0, 400.0
"""The performance cost's stage cost ``l_i = 0.01 e_c^2 + e_l^2 - 400 v`` (SPEC §5)."""

MHE_SINGLE = {"T": 10, "c": 0.8, "sigma": 1.0}
"""MHE settings ``(T, c, sigma)`` on a single surface (SPEC §4)."""

MHE_MULTI = {"T": 5, "c": 0.6, "sigma": 0.2}
"""MHE settings on several surfaces (SPEC §4)."""

MHE_NAMED = {"single": MHE_SINGLE, "multi": MHE_MULTI}
"""The two by name (``admpcc mhe check --settings``)."""

MHE_DEFAULT = MHE_MULTI
"""``MHEConfig``'s defaults, for a road whose grip the user does not know: the multi-surface
settings. They pass every case of ``admpcc mhe check``, the single-surface cases too, settle a
change of grip sooner, and see a zone that appears on road already verified dry, which the
build-up cannot (docs/build-up.md has the comparison). The built-in paper scenarios keep SPEC
§4's own pairing."""

DEADLINE_SHARE = 0.8
"""Share of the control period a controller's step may take by default (its deadline,
:attr:`admpcc.controllers.ControllerSettings.deadline_ms`): an answer must come within the period
it is for, and a fifth of it is left for the input to reach the actuators and for the operating
system's jitter."""

RACE_TIMEOUT_S = 300.0
"""Default wall-clock limit per lap of a race run in its own process (s, :mod:`admpcc.runs`):
several times what a lap of the paper track takes with IPOPT on a 2-core machine; raise it for
long circuits or slow machines."""

SOLVERS = ("ipopt", "fatrop")
"""The MPCC's NLP solvers: IPOPT with MUMPS (the reference) and FATROP (the fast path)."""

SOLVER = "fatrop"
"""Solver of an :class:`admpcc.mpcc.MPCC` built without one and of a race whose scenario names
none (every built-in scenario): the fast path, which laps every circuit IPOPT laps (issue 24's
sweeps); IPOPT stays selectable as the reference."""

GRIP = "map"
"""The adaptive controllers' (``a-mpcc``, ``ad-mpcc``) default ``grip``: plan each stage with a
friction map learned while driving (:mod:`admpcc.grip`). It changed no lap on one surface and
lapped at least as often as ``"none"`` on every multi-surface case measured (docs/sweeps/grip.md);
``"none"`` is the paper's controller, which ``admpcc reproduce`` races."""

GRIPS = ("none", "map")
"""The adaptive controllers' ``grip`` settings: plan every stage with the MHE's current estimate
(``none``, the paper's), or lower each stage's to a friction map's cautious value where that
stage is (``map``, :mod:`admpcc.grip`)."""

CAUTION = "build-up"
"""The friction map's default ``caution``: plan no more grip than verified plus one step. No
estimator knows a patch before the tyres touch it, so a controller at the dry limit everywhere
meets some zones too fast; building up, as a driver does, costs the first laps on a road the car
does not know instead (docs/build-up.md has the races). ``"none"`` is the controller of the
paper's method, which ``admpcc reproduce`` races without a map."""

CAUTIONS = ("none", "build-up")
"""How a friction map's controller treats grip it has not verified (:mod:`admpcc.grip`):
``none`` plans it at the MHE's estimate; ``build-up`` plans at most the verified grip plus one
step (``GripSettings.build_up``), the floor where nothing is verified, as a driver builds up to
the limit lap by lap."""

MHE_PRIORS = ("paper", "identified", "map")
"""Where the MHE's prior is centred (:mod:`admpcc.estimation.mhe`); ``map`` needs ``grip = "map"``."""
