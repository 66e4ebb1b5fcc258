"""The Diff-MPCC (paper eqs. 6-8, Algorithm 1): the MPCC's weights tuned on its closed loop.

* :mod:`.loss`: the performance cost ``l`` stage by stage.
* :mod:`.rollout`: :class:`DiffMPCC`, the closed loop through ``P_j`` and ``dl/dq``.
* :mod:`.algorithm`: Algorithm 1 (projected gradient on the box ``Q``).
* :mod:`.check`: the paper scenario, finite-difference checks, a traced Algorithm 1.
"""

from .algorithm import GAMMA0, Optimization, optimize
from .loss import stage_cost
from .rollout import DiffMPCC, Rollout

__all__ = ["DiffMPCC", "GAMMA0", "Optimization", "Rollout", "optimize", "stage_cost"]
