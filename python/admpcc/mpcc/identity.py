"""Which MPCC an artefact belongs to: an identity of the generated NLP and its settings.

States, label sets and PaIML models are made with one MPCC; their values mean nothing for
another (other rows, another cost, another horizon). :func:`nlp_identity` names the problem:
a hash of CasADi's serialisation of the NLP's cost and rows (the graph that C is generated from,
so any change of the formulation, the model or the vehicle changes it), of the rows' bounds and
of every setting that shapes the problem or its parameters. The solver's own options
(:data:`SOLVE_ONLY`) are left out: they change how a solve gets there, not the problem.
A CasADi release that serialises differently also changes it, which errs on the safe side.
"""

from __future__ import annotations

import functools
import hashlib

import casadi as ca

from ..model import VehicleParams
from ..model.twin import build_model
from ..provenance import stable_hash
from ..settings import to_dict
from .formulation import StageNLP
from .settings import MPCCConfig

SOLVE_ONLY = frozenset({"solver", "q", "compiled", "max_iter", "accept_violation", "max_wall_time", "tol"})
"""Settings of :class:`MPCCConfig` that are not part of the problem (``q``: the weights, which a
model predicts and a controller passes each step)."""

UNRECORDED = "unrecorded"
"""The identity of an artefact made before identities were recorded."""


def problem_settings(config: MPCCConfig) -> dict:
    """``config`` as a dict without :data:`SOLVE_ONLY`: what the identity hashes of the settings."""
    return {k: v for k, v in to_dict(config).items() if k not in SOLVE_ONLY}


@functools.lru_cache(maxsize=16)
def nlp_identity(config: MPCCConfig, params: VehicleParams | None = None) -> str:
    """The identity (16 hex digits) of the MPCC that ``config`` and the vehicle ``params``
    (default :class:`VehicleParams`) build (module docstring)."""
    params = params or VehicleParams()
    stages = StageNLP(config, params, build_model(params, config.dt, config.M).step)
    return _identity(stages.x, stages.p, stages.f, stages.g, stages.lbg, stages.ubg, config, params)


def mpcc_identity(mpcc) -> str:
    """:func:`nlp_identity` of a built :class:`admpcc.mpcc.MPCC`, from its own NLP, without building
    its stages a second time."""
    nlp = mpcc.nlp()
    return _identity(nlp["x"], nlp["p"], nlp["f"], nlp["g"], nlp["lbg"], nlp["ubg"], mpcc.config, mpcc.params)


def _identity(x, p, f, g, lbg, ubg, config: MPCCConfig, params) -> str:
    graph = ca.Function("nlp", [x, p], [f, g]).serialize()
    return stable_hash({"graph": hashlib.sha256(graph.encode()).hexdigest(),
                        "bounds": [list(map(float, lbg)), list(map(float, ubg))],
                        "settings": problem_settings(config), "vehicle": {k: getattr(params, k) for k in params.field_names()}})


def differences(recorded: dict | None, config: MPCCConfig) -> list[str]:
    """The problem settings where ``recorded`` (an artefact's MPCC settings, a dict) differs from
    ``config``'s, as ``name: recorded -> now``; empty where nothing is recorded or all agree."""
    if not isinstance(recorded, dict):
        return []
    now = problem_settings(config)
    return [f"{k}: {recorded.get(k, '(absent)')!r} -> {now.get(k, '(absent)')!r}"
            for k in sorted((set(now) | set(recorded)) - SOLVE_ONLY) if recorded.get(k) != now.get(k)]
