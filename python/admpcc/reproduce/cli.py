"""``admpcc reproduce``."""

from __future__ import annotations

import sys

from .. import cli_args as arg
from ..defaults import RACE_TIMEOUT_S
from ..executors import EXECUTORS


def add_parser(sub) -> None:
    r = sub.add_parser("reproduce", help="the paper's Tables I and II, its figures and a robustness table")
    r.add_argument("--out", type=arg.output_folder, default="runs/reproduce",
                   help="folder for the races, tables, figures and report.md")
    r.add_argument("--laps", type=arg.count, help="laps of Table I (default 10; --quick: 1)")
    r.add_argument("--solver", choices=["fatrop", "ipopt", "both"], default="both")
    r.add_argument("--variants", type=arg.natural, help="robustness layouts (default 20; --quick: 2)")
    r.add_argument("--seed", type=arg.natural, default=0, help="seed of the first robustness layout")
    r.add_argument("--executor", choices=EXECUTORS, default="dask", help="dask (default: a local cluster) or serial")
    r.add_argument("--workers", type=arg.count, help="local Dask workers (default: one per core)")
    r.add_argument("--scheduler", help="address of a running Dask scheduler")
    r.add_argument("--slurm", help="TOML file with a [slurm] table")
    r.add_argument("--model", help="PaIML model folder (default: the paper model "
                   "on its track, the any-track model elsewhere)")
    r.add_argument("--multi", default="multi-surface",
                   help="scenario of Table II and the robustness layouts (built-in name or TOML file; its laps "
                        "are Table II's: multi-surface-10 for 10 laps)")
    r.add_argument("--race-timeout", type=arg.non_negative, default=RACE_TIMEOUT_S, metavar="S",
                   help=f"stop a race after S seconds of wall time per lap (default {RACE_TIMEOUT_S:.0f}; 0: no limit)")
    r.add_argument("--tuned", action="append", default=[], metavar="CONTROLLER=FILE", type=_tuned,
                   help="also race mpcc or a-mpcc with the constants of an `admpcc tune` study (its best.toml), "
                        "as the row CONTROLLER-tuned; repeat for both")
    r.add_argument("--quick", action="store_true",
                   help="1 lap and 2 layouts: a first look in a few minutes (--laps and --variants still win)")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=main)


def _tuned(text: str) -> tuple[str, str]:
    """``CONTROLLER=FILE`` of ``--tuned``, the file checked to be a settings file."""
    import argparse

    from ..scenarios import ScenarioError, tuned_changes
    from .paper import TUNED

    name, _, path = text.partition("=")
    if name not in TUNED or not path:
        raise argparse.ArgumentTypeError(f"must be CONTROLLER=FILE with CONTROLLER one of {', '.join(TUNED)}, got {text!r}")
    try:
        tuned_changes(path)
    except ScenarioError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return name, path


def main(args) -> int:
    from ..executors import ExecutorError
    from ..paiml.model import read_sidecar
    from .pipeline import QUICK, reproduce

    laps = args.laps if args.laps is not None else (QUICK["laps"] if args.quick else 10)
    variants = args.variants if args.variants is not None else (QUICK["variants"] if args.quick else 20)
    solvers = ("fatrop", "ipopt") if args.solver == "both" else (args.solver,)
    try:
        if args.model is not None:  # here, not in each of the learned controllers' races
            read_sidecar(args.model)
        path = reproduce(args.out, laps, solvers, variants, args.seed, args.executor, args.workers, args.scheduler,
                         args.slurm, multi=args.multi, model=args.model, progress=not args.quiet,
                         timeout_per_lap_s=args.race_timeout, tuned=dict(args.tuned))
    except (ExecutorError, LookupError, ValueError, OSError) as e:
        print(f"admpcc reproduce: {e}", file=sys.stderr)
        return 2
    print(path)
    return 0
