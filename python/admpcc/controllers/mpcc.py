"""The paper's baseline controller: the MPCC with a fixed ``eta`` and fixed weights ``q``."""

from __future__ import annotations

import time

import numpy as np

from ..defaults import DT, ETA_GT, Q0, SOLVER, T_H
from ..model import VehicleParams
from .base import Action, Observation


class MPCCController:
    """The paper's baseline: MPCC with a fixed ``eta`` (default ``eta_gt``) and fixed ``q``."""

    name = "mpcc"

    def __init__(self, track, *, solver: str = SOLVER, T_h: int = T_H, dt: float = DT, q=Q0,
                 eta=None, params: VehicleParams | None = None, half_width: float | None = None):
        from ..model import ReferencePath
        from ..mpcc import MPCC, MPCCConfig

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
