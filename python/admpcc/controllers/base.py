"""What a controller sees and returns, and the interface every controller has.

A controller sees an :class:`Observation` (what the car's sensors and the lap counter give) and
returns an :class:`Action`: the input for the plant and what it used, for the logs. The paper's
four controllers are one loop (:class:`MPCCLoop`: the MPCC solved each period with an ``eta``
and a ``q``) with different sources of ``eta`` (fixed or the MHE's) and ``q`` (fixed or PaIML's).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..model import ReferencePath, VehicleParams
from ..mpcc import MPCC
from .settings import ControllerSettings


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
    the MPCC failed and the shifted previous plan was used; ``late`` True when the plan came after
    the step's deadline and the shifted previous plan was used instead; ``counts`` events of the
    step that the race summary adds up (e.g. ``paiml_clamped``, ``mpcc_capped``: the plan is the
    iterate of a solve stopped at its limit, :attr:`admpcc.mpcc.MPCCResult.capped`)."""

    u: np.ndarray
    eta: np.ndarray
    q: np.ndarray
    plan_xy: np.ndarray
    ref_xy: np.ndarray
    solver_ok: bool
    status: str
    timings_ms: dict[str, float] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    late: bool = False


class Controller(Protocol):
    """A controller of a race (:func:`admpcc.race.run_race`): configured once, then stepped."""

    name: str

    @property
    def failures(self) -> int:
        """Solver failures since the last ``reset``."""

    def reset(self, obs: Observation) -> None:
        """Start a run from ``obs``."""

    def act(self, obs: Observation) -> Action:
        """The input for the next control period, with what was used to find it."""


class MPCCLoop:
    """The MPCC of a track, solved every period: what every controller here shares.

    Built from the ``track`` (an :class:`admpcc.Track`; ``half_width``: its corridor, metres
    from the centre line to either edge, default the CSV's widths), the controller's
    ``settings`` (:class:`ControllerSettings`; ``settings.mpcc`` configures the
    :class:`admpcc.mpcc.MPCC`, and its ``q`` is the fixed weights where the controller has them)
    and the car's ``params``.
    """

    name = "mpcc"

    def __init__(self, track, settings: ControllerSettings | None = None, params: VehicleParams | None = None,
                 *, half_width: float | None = None):
        self.settings = ControllerSettings() if settings is None else settings
        if not isinstance(self.settings, ControllerSettings):
            raise TypeError(f"settings must be a ControllerSettings, got {type(self.settings).__name__}")
        self.params = params or VehicleParams()
        self.q = np.asarray(self.settings.mpcc.q, dtype=float)
        ref = ReferencePath.from_export(track.export(), half_width=half_width)
        self.mpcc = MPCC(ref, self.settings.mpcc, self.params)
        self.deadline_s = self.settings.deadline_s

    @classmethod
    def from_scenario(cls, track, scenario, params: VehicleParams | None = None):
        """The controller on ``track`` with the scenario's controller settings and corridor."""
        return cls(track, scenario.controller, params, half_width=scenario.half_width)

    @property
    def failures(self) -> int:
        return self.mpcc.failures

    def reset(self, obs: Observation) -> None:
        self.mpcc.reset(obs.state, obs.theta)

    def solve(self, obs: Observation, eta, q, started: float, timings_ms: dict, counts=None,
              eta_here=None) -> Action:
        """The MPCC at ``obs`` with ``eta`` (as :meth:`admpcc.mpcc.MPCC.solve` takes it) and ``q``,
        as the step's :class:`Action`; ``started`` is when the step began (``time.perf_counter``),
        ``timings_ms`` its parts so far, ``eta_here`` the ``eta`` at the car that the action
        reports (default: ``eta`` itself). The step's deadline (``settings.deadline_s``) counts
        from ``started``."""
        t0, cpu0 = time.perf_counter(), time.process_time()
        res = self.mpcc.solve(obs.state, obs.theta, q, eta, deadline=started + self.deadline_s)
        t1 = time.perf_counter()
        # CPU time beside wall time tells a solve that worked long from one that waited.
        timings = {**timings_ms, "mpcc": 1e3 * (t1 - t0), "mpcc_cpu": 1e3 * (time.process_time() - cpu0),
                   "total": 1e3 * (t1 - started)}
        used = eta if eta_here is None else eta_here
        return Action(u=res.u0, eta=np.asarray(used, dtype=float), q=np.asarray(q, dtype=float),
                      plan_xy=res.x_pred[:, :2], ref_xy=res.ref_xy, solver_ok=res.success, status=res.status,
                      timings_ms=timings, counts={**(counts or {}), "mpcc_capped": int(res.capped)},
                      late=res.late)

