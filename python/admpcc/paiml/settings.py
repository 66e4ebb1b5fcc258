"""Settings of PaIML in the control loop (the learned controllers ``diff-mpcc`` and ``ad-mpcc``)."""

from __future__ import annotations

from dataclasses import dataclass

from .. import settings as check


@dataclass(frozen=True)
class PaimlSettings:
    """Which model predicts ``q`` and how often."""

    model: str | None = None
    """The model folder (UBJ boosters and ``paiml.json``); None: the paper model on its track, the
    any-track model elsewhere (:func:`admpcc.paiml.model_for_track`)."""
    q_period: int = 1
    """Control steps between two predictions of ``q`` (held in between); 1: every step."""

    def __post_init__(self):
        check.check_fields(self, {"model": check.optional(check.text), "q_period": check.integer()})
