"""A-MPCC: the MPCC with the road estimated by the MHE, fixed weights ``q``."""

from __future__ import annotations

import time

from ..defaults import ETA_GT, MHE_SINGLE
from .base import Action, MPCCLoop, Observation


def make_mhe(loop: MPCCLoop, mhe_T: int, mhe_c: float, mhe_sigma: float, dt: float):
    """The MHE of an adaptive controller (paper eq. 4, :mod:`admpcc.estimation`), prior ``eta_gt``."""
    from ..estimation import MHE

    return MHE(T=mhe_T, c=mhe_c, sigma=mhe_sigma, eta_gt=ETA_GT, params=loop.params, dt=dt)


class AMPCCController(MPCCLoop):
    """A-MPCC: the MPCC solved with the MHE's ``eta``, fixed ``q``.

    The MHE is fed each measured state with the input the plant applied since the previous one
    (``Observation.u_prev``), then the MPCC solves with the fresh estimate. ``mhe_T``, ``mhe_c``,
    ``mhe_sigma``: the MHE's window, forgetting factor and prior weight (SPEC §4); the other
    settings are :class:`MPCCLoop`'s.
    """

    name = "a-mpcc"

    def __init__(self, track, *, mhe_T: int = MHE_SINGLE["T"], mhe_c: float = MHE_SINGLE["c"],
                 mhe_sigma: float = MHE_SINGLE["sigma"], **settings):
        super().__init__(track, **settings)
        self.mhe = make_mhe(self, mhe_T, mhe_c, mhe_sigma, self.mpcc.config.dt)

    def reset(self, obs: Observation) -> None:
        self.mhe.reset()
        super().reset(obs)

    def act(self, obs: Observation) -> Action:
        t0 = time.perf_counter()
        eta = self.mhe.update(obs.state, obs.u_prev)
        return self.solve(obs, eta, self.q, t0, {"mhe": 1e3 * (time.perf_counter() - t0)})
