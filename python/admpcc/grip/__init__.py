"""Grip memory: a map of the road's peak friction over the lap, learned from the MHE where the
data identify it, and the per-stage ``eta`` an adaptive controller plans with from it
(:class:`GripMap`, :class:`GripBelief`; the controllers' ``grip = "map"``)."""

from .belief import GripBelief
from .map import GripMap, GripSettings

__all__ = ["GripBelief", "GripMap", "GripSettings"]
