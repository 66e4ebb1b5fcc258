"""The paper's controllers behind one interface (``reset``, ``act``).

* ``mpcc`` (:mod:`.mpcc`): the MPCC with the nominal ``eta_gt`` and fixed weights ``q``.
* ``a-mpcc`` (:mod:`.ampcc`): the MHE's ``eta``, fixed ``q``.
* ``diff-mpcc``: ``eta_gt``, PaIML ``q``; ``ad-mpcc``: the MHE's ``eta`` and PaIML ``q`` from it.

:func:`make_controller` builds one by name from a scenario (:mod:`.registry`); every controller
is a :class:`Controller` (:mod:`.base`).
"""

from .ampcc import AMPCCController
from .base import Action, Controller, NotAvailableError, Observation
from .mpcc import MPCCController
from .registry import CONTROLLERS, make_controller

__all__ = ["AMPCCController", "Action", "CONTROLLERS", "Controller", "MPCCController",
           "NotAvailableError", "Observation", "make_controller"]
