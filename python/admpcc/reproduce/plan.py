"""The races of a reproduction: Table I, Table II, and the robustness variants.

Robustness variants: the multi-surface scenario with its zones replaced by a seeded random
layout per variant (:func:`admpcc.layouts.zone_layout` with ``numpy.random.default_rng(seed +
variant)``); ``mu`` 1.2 elsewhere as in the paper's multi-surface lap.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..layouts import zone_layout
from ..scenarios import load_scenario, tuned_changes
from .paper import ROWS


@dataclass(frozen=True)
class RaceSpec:
    """One race of the plan: ``table`` (``I``, ``II`` or ``robust``), ``scenario`` (a built-in
    name or a TOML path), controller, solver, laps, ``zones`` ((start_m, end_m, mu), replacing
    the scenario's; ``None`` keeps them), ``variant`` (robustness only), ``model`` (PaIML model
    folder, ``None``: the track's shipped one), ``log`` (write ``run.mcap`` and the race's plots), ``grip``
    (``none``: the paper's adaptive controllers plan with the MHE's estimate alone), ``name`` (the
    row's name where it is not the controller's: ``mpcc-tuned``), ``changes`` (dotted scenario
    changes: a tuned controller's settings)."""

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
    name: str | None = None
    changes: dict | None = None

    def to_dict(self) -> dict:
        return asdict(self)


def build_plan(single: str, multi: str, laps: int, solvers, variants: int, seed: int, multi_length_m: float,
               controllers=ROWS, model: str | None = None, tuned: dict | None = None) -> list[RaceSpec]:
    """Table I (``single``, ``laps`` laps), Table II (``multi``, its own laps: 1 for the paper's,
    10 for ``multi-surface-10``) and ``variants`` robustness layouts of ``multi`` (1 lap), every
    controller with every solver; ``tuned`` (controller -> ``best.toml`` of ``admpcc tune``) adds
    that controller with the tuned settings as the row ``NAME-tuned``."""
    rows = [(c, c, None) for c in controllers]
    rows += [(f"{c}-tuned", c, tuned_changes(path)) for c, path in (tuned or {}).items()]
    multi_laps = load_scenario(multi).laps
    plan = []
    for solver in solvers:
        for name, c, changes in rows:
            extra = {"model": model, "name": name if name != c else None, "changes": changes}
            plan.append(RaceSpec(f"I-{solver}-{name}", "I", single, c, solver, laps, **extra))
            plan.append(RaceSpec(f"II-{solver}-{name}", "II", multi, c, solver, multi_laps, **extra))
    for v in range(variants):
        zones = zone_layout(multi_length_m, np.random.default_rng(seed + v))
        for solver in solvers:
            for name, c, changes in rows:
                plan.append(RaceSpec(f"robust{v:03d}-{solver}-{name}", "robust", multi, c, solver, 1, zones=zones,
                                     variant=v, model=model, log=False, name=name if name != c else None,
                                     changes=changes))
    return plan
