"""The paper's controllers behind one interface (``reset``, ``act``).

* ``mpcc`` (:mod:`.mpcc`): the MPCC with the nominal ``eta_gt`` and fixed weights ``q``.
* ``a-mpcc`` (:mod:`.ampcc`): the MHE's ``eta``, fixed ``q``.
* ``diff-mpcc`` (:mod:`.diff_mpcc`): ``eta_gt``, PaIML's ``q``.
* ``ad-mpcc`` (:mod:`.ad_mpcc`): the MHE's ``eta`` and PaIML's ``q`` from it.
* ``oracle`` (:mod:`.oracle`): the true surface's ``eta`` at every stage, fixed ``q``: the
  reference the adaptive controllers are measured against, not one a car could run.

Every controller is built from ``(track, settings, params)``: the track, its
:class:`ControllerSettings` (:mod:`.settings`, the one tree of settings) and the car;
:func:`make_controller` builds one by name from a scenario (:mod:`.registry`). Every controller
is a :class:`Controller` (:mod:`.base`), and all share :class:`MPCCLoop`.
"""

from .._lazy import lazy

_EXPORTS = {"ADMPCCController": "ad_mpcc", "AMPCCController": "ampcc", "Action": "base", "Controller": "base",
            "MPCCLoop": "base", "Observation": "base", "DiffMPCCController": "diff_mpcc",
            "MPCCController": "mpcc", "OracleController": "oracle", "CONTROLLERS": "registry", "make_controller": "registry",
            "ControllerSettings": "settings"}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy(globals(), _EXPORTS)
