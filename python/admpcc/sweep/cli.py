"""``admpcc sweep``."""

from __future__ import annotations

import sys

from .. import cli_args as arg
from ..defaults import GRIPS
from ..executors import EXECUTORS


def add_parser(sub) -> None:
    p = sub.add_parser("sweep", help="the same race on many tracks: a table and a montage of the trajectories")
    p.add_argument("--tracks", nargs="+", type=arg.names, required=True,
                   help="track names or CSV paths (space- or comma-separated), or 'all' (every track on the "
                        "search path, `admpcc tracks list`)")
    p.add_argument("--controller", default="mpcc", choices=["mpcc", "a-mpcc", "diff-mpcc", "ad-mpcc", "oracle"])
    p.add_argument("--scenario", default="single-surface",
                   help="built-in name (quick, kart-multi, single-surface, multi-surface) or a TOML file; "
                        "its track is replaced by each of --tracks")
    p.add_argument("--scale", type=arg.positive, help="track scale (default: the scenario's)")
    p.add_argument("--laps", type=arg.count, help="laps per race (default: the scenario's)")
    p.add_argument("--solver", choices=["fatrop", "ipopt", "both"], help="MPCC solver (default: the scenario's)")
    p.add_argument("--model", help="PaIML model folder of diff-mpcc and ad-mpcc (default: the paper model "
                   "on its track, the any-track model elsewhere)")
    p.add_argument("--zones-seed", type=arg.natural,
                   help="replace the scenario's surface zones by a seeded layout per track (1-3 zones, "
                        "admpcc.reproduce's robustness layouts; track k gets seed ZONES_SEED + k)")
    p.add_argument("--grip", choices=GRIPS, help="a-mpcc/ad-mpcc friction map (default: the scenario's)")
    p.add_argument("--executor", choices=EXECUTORS, default="dask", help="dask (default: a local cluster) or serial")
    p.add_argument("--workers", type=arg.count, help="local Dask workers (default: one per core)")
    p.add_argument("--scheduler", help="address of a running Dask scheduler")
    p.add_argument("--slurm", help="TOML file with a [slurm] table")
    p.add_argument("--out", type=arg.output_folder, default="runs/sweep",
                   help="folder for the races, sweep.csv, sweep.md and montage.png")
    p.add_argument("--realtime", action="store_true",
                   help="each race against the wall clock, one control period per dt (as on a car: "
                        "measures the controller's timing without running the CPUs flat out)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=main)


def main(args) -> int:
    """Run the sweep, print its Markdown table and the files written; 1 if a race did not run."""
    from ..executors import ExecutorError
    from ..paiml.model import read_sidecar
    from .pipeline import sweep

    solvers = ("fatrop", "ipopt") if args.solver == "both" else (args.solver,)
    try:
        if args.model is not None:  # here, not in every race of the sweep
            read_sidecar(args.model)
        result = sweep(args.tracks, args.controller, args.scenario, solvers, args.scale, args.laps, args.model,
                       args.out, args.executor, args.workers, args.scheduler, args.slurm, progress=not args.quiet,
                       zones_seed=args.zones_seed, grip=args.grip, realtime=args.realtime)
    except (ExecutorError, LookupError, ValueError, OSError) as e:
        print(f"admpcc sweep: {e}", file=sys.stderr)
        return 2
    print(result.markdown.read_text())
    files = [result.csv, result.markdown] + ([result.montage] if result.montage else [])
    print("wrote " + ", ".join(str(f) for f in files))
    return 1 if any(r.get("error") for r in result.rows) else 0
