"""A-MPCC: the MPCC with the road estimated by the MHE, fixed weights ``q``."""

from __future__ import annotations

import time

from ..defaults import DT, ETA_GT, MHE_SINGLE, Q0, SOLVER, T_H
from ..model import VehicleParams
from .base import Action, Observation
from .mpcc import MPCCController


class AMPCCController:
    """A-MPCC: the MPCC solved with the MHE's ``eta`` (paper eq. 4, :mod:`admpcc.mhe`), fixed ``q``.

    The MHE is fed each measured state with the input the plant applied since the previous one
    (``Observation.u_prev``), then the MPCC solves with the fresh estimate.
    """

    name = "a-mpcc"

    def __init__(self, track, *, solver: str = SOLVER, T_h: int = T_H, dt: float = DT, q=Q0,
                 mhe_T: int = MHE_SINGLE["T"], mhe_c: float = MHE_SINGLE["c"],
                 mhe_sigma: float = MHE_SINGLE["sigma"], params: VehicleParams | None = None,
                 half_width: float | None = None):
        from ..estimation import MHE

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
