"""The paper's controllers behind one interface (``reset``, ``act``).

* ``mpcc`` (:mod:`.mpcc`): the MPCC with the nominal ``eta_gt`` and fixed weights ``q``.
* ``a-mpcc`` (:mod:`.ampcc`): the MHE's ``eta``, fixed ``q``.
* ``diff-mpcc`` (:mod:`.diff_mpcc`): ``eta_gt``, PaIML's ``q``.
* ``ad-mpcc`` (:mod:`.ad_mpcc`): the MHE's ``eta`` and PaIML's ``q`` from it.

:func:`make_controller` builds one by name from a scenario (:mod:`.registry`); every controller
is a :class:`Controller` (:mod:`.base`), and all four share :class:`MPCCLoop`.
"""

from .ad_mpcc import ADMPCCController
from .ampcc import AMPCCController
from .base import Action, Controller, MPCCLoop, Observation
from .diff_mpcc import DiffMPCCController
from .mpcc import MPCCController
from .registry import CONTROLLERS, make_controller

__all__ = ["ADMPCCController", "AMPCCController", "Action", "CONTROLLERS", "Controller", "DiffMPCCController",
           "MPCCController", "MPCCLoop", "Observation", "make_controller"]
