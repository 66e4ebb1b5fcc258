"""The controllers of the paper behind one interface (``reset``, ``act``).

* ``mpcc``: the MPCC with the nominal ``eta_gt`` and fixed weights ``q``.
* ``a-mpcc``: MHE ``eta``, fixed ``q``; ``diff-mpcc``: ``eta_gt``, PaIML ``q``;
  ``ad-mpcc``: MHE ``eta`` and PaIML ``q`` from it. These three arrive with their issues.

A controller sees an :class:`Observation` (what the car's sensors and the lap counter give) and
returns an :class:`Action`: the input for the plant and what it used, for the logs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .vehicle import ETA_GT, VehicleParams


@dataclass(frozen=True)
class Observation:
    """``u_prev`` is the input the plant applied over the last period (zeros at the start)."""

    time: float
    state: np.ndarray
    theta: float
    progress: float
    laps: int
    u_prev: np.ndarray


@dataclass
class Action:
    """``u`` for the plant; ``eta`` and ``q`` the controller used; ``plan_xy`` and ``ref_xy`` its
    predicted and reference paths; ``timings_ms`` each part of the step; ``solver_ok`` False when
    the MPCC failed and the shifted previous plan was used."""

    u: np.ndarray
    eta: np.ndarray
    q: np.ndarray
    plan_xy: np.ndarray
    ref_xy: np.ndarray
    solver_ok: bool
    status: str
    timings_ms: dict[str, float] = field(default_factory=dict)


class NotAvailableError(RuntimeError):
    """A controller whose issue has not landed yet."""


class MPCCController:
    """The paper's baseline: MPCC with a fixed ``eta`` (default ``eta_gt``) and fixed ``q``."""

    name = "mpcc"

    def __init__(self, track, *, solver: str = "fatrop", T_h: int = 20, dt: float = 0.05,
                 q=(1.0, 1000.0, 250.0), eta=None, params: VehicleParams | None = None,
                 half_width: float | None = None):
        from .mpcc import MPCC, MPCCConfig
        from .reference import ReferencePath

        self.params = params or VehicleParams()
        self.q = np.asarray(q, dtype=float)
        self.eta = np.asarray(ETA_GT if eta is None else eta, dtype=float)
        ref = ReferencePath.from_export(track.export(), half_width=half_width)
        self.mpcc = MPCC(ref, MPCCConfig(T_h=T_h, dt=dt, solver=solver, q=tuple(self.q)), self.params)

    @property
    def failures(self) -> int:
        return self.mpcc.failures

    def reset(self, obs: Observation) -> None:
        self.mpcc.reset(obs.state, obs.theta)

    def act(self, obs: Observation) -> Action:
        t0 = time.perf_counter()
        res = self.mpcc.solve(obs.state, obs.theta, self.q, self.eta)
        ms = 1e3 * (time.perf_counter() - t0)
        return Action(u=res.u0, eta=self.eta, q=self.q, plan_xy=res.x_pred[:, :2], ref_xy=res.ref_xy,
                      solver_ok=res.success, status=res.status, timings_ms={"mpcc": ms, "total": ms})


class AMPCCController:
    """A-MPCC: the MPCC solved with the MHE's ``eta`` (paper eq. 4, :mod:`admpcc.mhe`), fixed ``q``.

    The MHE is fed each measured state with the input the plant applied since the previous one
    (``Observation.u_prev``), then the MPCC solves with the fresh estimate.
    """

    name = "a-mpcc"

    def __init__(self, track, *, solver: str = "fatrop", T_h: int = 20, dt: float = 0.05,
                 q=(1.0, 1000.0, 250.0), mhe_T: int = 10, mhe_c: float = 0.8, mhe_sigma: float = 1.0,
                 params: VehicleParams | None = None, half_width: float | None = None):
        from .mhe import MHE

        self.base = MPCCController(track, solver=solver, T_h=T_h, dt=dt, q=q, params=params,
                                   half_width=half_width)
        self.q = self.base.q
        self.mhe = MHE(T=mhe_T, c=mhe_c, sigma=mhe_sigma, eta_gt=ETA_GT, params=self.base.params, dt=dt)

    @property
    def failures(self) -> int:
        return self.base.failures

    def reset(self, obs: Observation) -> None:
        self.mhe.reset()
        self.base.reset(obs)

    def act(self, obs: Observation) -> Action:
        t0 = time.perf_counter()
        eta = self.mhe.update(obs.state, obs.u_prev)
        t1 = time.perf_counter()
        res = self.base.mpcc.solve(obs.state, obs.theta, self.q, eta)
        t2 = time.perf_counter()
        timings = {"mhe": 1e3 * (t1 - t0), "mpcc": 1e3 * (t2 - t1), "total": 1e3 * (t2 - t0)}
        return Action(u=res.u0, eta=eta, q=self.q, plan_xy=res.x_pred[:, :2], ref_xy=res.ref_xy,
                      solver_ok=res.success, status=res.status, timings_ms=timings)


CONTROLLERS = ("mpcc", "a-mpcc", "diff-mpcc", "ad-mpcc")


def make_controller(name: str, track, scenario, params: VehicleParams | None = None):
    """The controller ``name`` configured from the scenario's controller settings."""
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(CONTROLLERS)}")
    c = scenario.controller
    if name == "mpcc":
        return MPCCController(track, solver=c.solver, T_h=c.T_h, dt=scenario.dt, q=c.q, params=params,
                              half_width=scenario.half_width)
    if name == "a-mpcc":
        return AMPCCController(track, solver=c.solver, T_h=c.T_h, dt=scenario.dt, q=c.q, mhe_T=c.mhe.T,
                               mhe_c=c.mhe.c, mhe_sigma=c.mhe.sigma, params=params,
                               half_width=scenario.half_width)
    raise NotAvailableError(f"controller {name!r} is not available yet (implemented so far: 'mpcc', 'a-mpcc')")
