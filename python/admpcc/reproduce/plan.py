"""The races of a reproduction: Table I, Table II, and the robustness variants.

Robustness variants: the multi-surface scenario with its zones replaced by a seeded random
layout per variant (``numpy.random.default_rng(seed + variant)``): 1 to 3 zones (uniform), each
``ZONE_LENGTH_M`` long (uniform), placed uniformly on the lap without overlap and at least
``ZONE_GAP_M`` apart, not across the start line, each with its own peak friction uniform in
``ZONE_MU``; ``mu`` 1.2 elsewhere as in the paper's multi-surface lap.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .paper import CONTROLLERS

ZONE_COUNT = (1, 3)
ZONE_LENGTH_M = (40.0, 120.0)
ZONE_MU = (0.55, 0.95)
ZONE_GAP_M = 30.0


@dataclass(frozen=True)
class RaceSpec:
    """One race of the plan: ``table`` (``I``, ``II`` or ``robust``), ``scenario`` (a built-in
    name or a TOML path), controller, solver, laps, ``zones`` ((start_m, end_m, mu), replacing
    the scenario's; ``None`` keeps them), ``variant`` (robustness only), ``model`` (PaIML model
    folder, ``None``: the track's shipped one), ``log`` (write ``run.mcap`` and the race's plots), ``grip``
    (``none``: the paper's adaptive controllers plan with the MHE's estimate alone)."""

    key: str
    table: str
    scenario: str
    controller: str
    solver: str
    laps: int
    zones: tuple | None = None
    variant: int | None = None
    model: str | None = None
    log: bool = True
    grip: str = "none"

    def to_dict(self) -> dict:
        return asdict(self)


def zone_layout(length_m: float, rng: np.random.Generator, tries: int = 1000) -> tuple:
    """One random layout on a lap of ``length_m`` metres (module docstring)."""
    n = int(rng.integers(ZONE_COUNT[0], ZONE_COUNT[1] + 1))
    for _ in range(tries):
        lengths = rng.uniform(*ZONE_LENGTH_M, size=n)
        starts = np.sort(rng.uniform(0.0, length_m - lengths.max(), size=n))
        ends = starts + lengths
        if np.all(starts[1:] >= ends[:-1] + ZONE_GAP_M) and ends[-1] < length_m:
            mus = rng.uniform(*ZONE_MU, size=n)
            return tuple((round(float(s), 1), round(float(e), 1), round(float(m), 3)) for s, e, m in zip(starts, ends, mus))
    raise ValueError(f"no layout of {n} zones fits a lap of {length_m:.0f} m")


def build_plan(single: str, multi: str, laps: int, solvers, variants: int, seed: int, multi_length_m: float,
               controllers=CONTROLLERS, model: str | None = None) -> list[RaceSpec]:
    """Table I (``single``, ``laps`` laps), Table II (``multi``, its own laps: 1 for the paper's,
    10 for ``multi-surface-10``) and ``variants`` robustness layouts of ``multi`` (1 lap), every
    controller with every solver."""
    from ..scenarios import load_scenario

    multi_laps = load_scenario(multi).laps
    plan = []
    for solver in solvers:
        for c in controllers:
            plan.append(RaceSpec(f"I-{solver}-{c}", "I", single, c, solver, laps, model=model))
            plan.append(RaceSpec(f"II-{solver}-{c}", "II", multi, c, solver, multi_laps, model=model))
    for v in range(variants):
        zones = zone_layout(multi_length_m, np.random.default_rng(seed + v))
        for solver in solvers:
            for c in controllers:
                plan.append(RaceSpec(f"robust{v:03d}-{solver}-{c}", "robust", multi, c, solver, 1, zones=zones,
                                     variant=v, model=model, log=False))
    return plan
