"""What a label depends on: the generation settings and the problem (track, car, horizon).

Two runs with the same :func:`settings_hash` give the same label for the same state, so a label
set may be continued by any run with that hash and by no other.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..defaults import ITERS, Q0, Q_HIGH, Q_LOW, SOLVER, SOLVERS, H
from ..diff import GAMMA0
from ..provenance import stable_hash
from ..settings import to_dict
from ..smoothed import EPS1, EPS2


class LabelError(ValueError):
    """A label set or states file that cannot be used as asked; the message says why."""


@dataclass(frozen=True)
class LabelSettings:
    """Algorithm 1's settings for every label of a set."""

    H: int = H
    """Closed-loop horizon of the performance cost, steps (SPEC §5: 100)."""
    iters: int = ITERS
    """Rollouts of Algorithm 1 per label (SPEC §7: 10)."""
    solver: str = SOLVER
    """The MPCC's solver: the first rollout's stage-0 solve and the validation rollouts."""
    gamma0: float = GAMMA0
    """Algorithm 1's largest change of ``log q`` per iteration."""
    tol: float = 1e-6
    """Newton's tolerance on ``P_j``'s residual in the rollouts."""
    validate: bool = True
    """Drive the label's ``q`` and ``Q0`` with the real MPCC on the plant for ``H`` and ``2 H``
    steps from the label's state (the ``val_*`` columns)."""

    def __post_init__(self):
        if self.H < 1 or self.iters < 1:
            raise LabelError(f"--H and --iters must be >= 1, got {self.H} and {self.iters}")
        if self.solver not in SOLVERS:
            raise LabelError(f"unknown solver {self.solver!r}; choose one of {', '.join(SOLVERS)}")


def problem_spec(scenario, track_points, settings: LabelSettings) -> dict:
    """The problem every label of a states file shares: the track's points (so that a worker
    needs no track file), its scale and half width, the control period and the whole MPCC
    configuration of the states' scenario (:func:`admpcc.settings.to_dict`), with the labels'
    solver."""
    x, y, w_right, w_left = (np.asarray(a, dtype=float).tolist() for a in track_points)
    mpcc = dataclasses.replace(scenario.controller.mpcc, solver=settings.solver)
    return {"track": scenario.track, "scale": scenario.scale, "half_width": scenario.half_width,
            "dt": scenario.dt, "mpcc": to_dict(mpcc), "points": {"x": x, "y": y, "w_right": w_right, "w_left": w_left}}


def settings_hash(settings: LabelSettings, problem: dict) -> str:
    """The hash of everything a label's values depend on besides its state."""
    return stable_hash({"settings": dataclasses.asdict(settings), "problem": problem, "q0": Q0,
                        "box": [Q_LOW, Q_HIGH], "smoothing": [EPS1, EPS2]})
