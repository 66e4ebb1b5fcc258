"""Scenarios: the track, its surface, the start, the length of the run, and controller settings.

Built in (see :data:`BUILTIN_SCENARIOS`): ``quick`` (one lap of the project's own ``kart`` track
at mu 1.2; the quick-start default), ``kart-multi`` (the same with the track's default surface
layout of slippery zones) and the paper's two scenarios
``single-surface`` and ``multi-surface`` (SPEC section 6, Oschersleben x 0.25), and
``multi-surface-10``: the multi-surface zones on each of 10 laps, where a controller that
remembers the slippery zones can brake for them from lap 2 on (:mod:`admpcc.grip`).

A custom scenario is a TOML file; every key is optional except ``track``::

    description = "free text"
    track = "kart"          # a track name, or a CSV path (relative to this file)
    scale = 1.0             # positions (and CSV widths) are multiplied by this
    half_width = 4.0        # metres centre line -> either edge; default: the CSV's widths
    vx0 = 10.0              # initial speed, m/s, at theta = 0 on the centre line
    laps = 1
    dt = 0.05               # control period, s

    [surface]               # default: the track's NAME.surface.toml, else mu 1.2 everywhere
    mu = 1.2                # peak friction outside the zones
    [[surface.zones]]       # per lap, must not overlap, do not wrap over the start line
    start_m = 250.0         # metres along the (scaled) centre line ...
    end_m = 300.0
    mu = 0.75
    [[surface.zones]]
    start_frac = 0.8        # ... or fractions of the lap length
    end_frac = 0.9
    mu = 0.7
    [[surface.changes]]     # optional: from lap 5 on (laps 2.., increasing) the surface is this
    lap = 5
    mu = 1.2                # default: surface.mu
    zones = [{ start_m = 500.0, end_m = 560.0, mu = 0.6 }]   # default: none

    [controller]            # admpcc.controllers.ControllerSettings
    mu = 0.7                # peak friction mpcc and diff-mpcc plan with (default: eta_gt's 1.2)
    [controller.mpcc]       # any field of admpcc.mpcc.MPCCConfig
    solver = "ipopt"        # or "fatrop" (default: admpcc.defaults.SOLVER)
    T_h = 20                # MPCC horizon, stages
    q = [2.0, 800.0, 300.0]  # q_c, q_l, q_v of mpcc and a-mpcc (default: admpcc.defaults.Q0)
    [controller.mhe]        # any field of admpcc.estimation.MHEConfig (a-mpcc, ad-mpcc)
    T = 10                  # window length, samples
    prior = "paper"         # its centre: "paper" (eta_gt), "identified" or "map"
    [controller.grip]       # any field of admpcc.grip.GripSettings (a-mpcc, ad-mpcc)
    mode = "map"            # a friction map (default) or "none" (the paper's)
    margin = 1.0            # the map's cautious value: mean - margin x its standard error
    [controller.paiml]      # admpcc.paiml.PaimlSettings (diff-mpcc, ad-mpcc)
    model = "models/mine"   # model folder (default: the paper model on its track, else any-track)
    q_period = 1            # control steps between two predictions of q

The MPCC's stage is the control period: ``controller.mpcc.dt`` is always ``dt`` (a file that sets
it to anything else is refused). A track's surface layout file (``tracks/kart.surface.toml``) has
the same ``[surface]`` table; its metre zones refer to the unscaled track and are scaled with it.
Unknown keys and bad values raise :class:`ScenarioError` naming the file and the field.

:meth:`Scenario.to_dict` gives the scenario as the document it is read from (every setting
written out), :func:`parse_scenario` reads it back to an equal scenario, and
:meth:`Scenario.with_changes` applies dotted changes (``{"controller.mpcc.solver": "ipopt"}``),
checked as a file's: what ``admpcc race``'s options and a planned race's spec change.
"""

from .builtin import BUILTIN_SCENARIOS, OVERRIDES, load_scenario, load_with
from .scenario import (Scenario, ScenarioError, SurfaceChange, SurfaceZone, parse_scenario, parse_surface,
                       tuned_changes, zone_tables)

__all__ = ["BUILTIN_SCENARIOS", "OVERRIDES", "Scenario", "ScenarioError", "SurfaceChange", "SurfaceZone",
           "load_scenario", "load_with", "parse_scenario", "parse_surface", "tuned_changes", "zone_tables"]
