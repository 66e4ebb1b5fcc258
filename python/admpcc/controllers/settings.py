"""The settings of a controller: one tree, each part owned by the component it configures.

``ControllerSettings`` holds :class:`admpcc.mpcc.MPCCConfig` (``mpcc``), the MHE's
:class:`admpcc.estimation.MHEConfig` (``mhe``, the adaptive controllers), the grip map's
:class:`admpcc.grip.GripSettings` (``grip``, the adaptive controllers) and
:class:`admpcc.paiml.PaimlSettings` (``paiml``, the learned controllers). A scenario's
``[controller]``, ``[controller.mpcc]``, ``[controller.mhe]``, ``[controller.grip]`` and
``[controller.paiml]`` tables fill them field by field (:func:`admpcc.settings.from_dict`); each
controller takes the parts it uses and ignores the rest, so one tree configures all four.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .. import settings as check
from ..defaults import DEADLINE_SHARE
from ..estimation.settings import MHEConfig
from ..grip.map import GripSettings
from ..mpcc.settings import MPCCConfig
from ..paiml.settings import PaimlSettings


@dataclass(frozen=True)
class ControllerSettings:
    """Everything a controller is configured with (module docstring)."""

    mpcc: MPCCConfig = field(default_factory=MPCCConfig)
    """The MPCC: horizon, solver, the fixed weights ``q`` of ``mpcc`` and ``a-mpcc``, limits."""
    mhe: MHEConfig = field(default_factory=MHEConfig)
    """The MHE of ``a-mpcc`` and ``ad-mpcc``."""
    grip: GripSettings = field(default_factory=GripSettings)
    """The friction map of ``a-mpcc`` and ``ad-mpcc`` (``grip.mode``: whether they use one)."""
    paiml: PaimlSettings = field(default_factory=PaimlSettings)
    """The learned weights of ``diff-mpcc`` and ``ad-mpcc``."""
    mu: float | None = None
    """The peak friction whose ``eta(mu)`` the fixed-``eta`` controllers (``mpcc``,
    ``diff-mpcc``) plan with; None: SPEC's ``eta_gt`` (mu 1.2), the paper's choice."""
    tuned: str | None = None
    """A settings file of ``admpcc tune`` (its ``best.toml``) whose ``[controller]`` tables this
    scenario's were filled from (they override it key by key); None: none. Kept for the record."""
    deadline_ms: float | None = None
    """Wall time a control step may take, ms, everything the controller does (MHE, PaIML, MPCC):
    a plan that comes later is not used, and the step applies the shifted previous plan instead
    (as after a failed solve), counted as late. None: :data:`admpcc.defaults.DEADLINE_SHARE` of
    the control period (40 ms at 50 ms); a very large value turns it off (a run then does not
    depend on the machine's speed)."""

    @property
    def deadline_s(self) -> float:
        """The step's deadline, s (:attr:`deadline_ms`)."""
        return DEADLINE_SHARE * self.mpcc.dt if self.deadline_ms is None else self.deadline_ms / 1e3

    def __post_init__(self):
        for name, kind in (("mpcc", MPCCConfig), ("mhe", MHEConfig), ("grip", GripSettings),
                           ("paiml", PaimlSettings)):
            if not isinstance(getattr(self, name), kind):
                raise check.SettingsError(name, f"must be a {kind.__name__}, got {getattr(self, name)!r}")
        check.check_fields(self, {"mu": check.optional(check.friction), "tuned": check.optional(check.text),
                                  "deadline_ms": check.optional(check.positive)})
        if self.mhe.prior == "map" and self.grip.mode != "map":
            raise check.SettingsError("mhe.prior", "'map' needs grip.mode = \"map\"")
