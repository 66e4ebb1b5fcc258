"""What a controller sees and returns, and the interface every controller has.

A controller sees an :class:`Observation` (what the car's sensors and the lap counter give) and
returns an :class:`Action`: the input for the plant and what it used, for the logs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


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

