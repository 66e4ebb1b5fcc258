"""The Diff-MPCC (paper eqs. 6-8, Algorithm 1): the MPCC's weights tuned on its closed loop.

* :mod:`.loss`: the performance cost ``l`` stage by stage.
* :mod:`.rollout`: :class:`DiffMPCC`, the closed loop through ``P_j`` and ``dl/dq``.
* :mod:`.algorithm`: Algorithm 1 (projected gradient on the box ``Q``).
* :mod:`.check`: the paper scenario, finite-difference checks, a traced Algorithm 1.
"""

from .._lazy import lazy

_EXPORTS = {"GAMMA0": "algorithm", "Optimization": "algorithm", "optimize": "algorithm", "stage_cost": "loss",
            "DiffMPCC": "rollout", "Rollout": "rollout"}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy(globals(), _EXPORTS)
