"""``admpcc labels collect | generate | info | plot``."""

from __future__ import annotations

import json
import sys

from .. import cli_args as arg
from ..defaults import ITERS, SOLVER, SOLVERS, H
from ..executors import EXECUTORS


def add_parser(sub) -> None:
    labels = sub.add_parser("labels", help="Diff-MPCC labels for PaIML: collect states, run Algorithm 1 on each")
    lsub = labels.add_subparsers(dest="labels_cmd", required=True)
    c = lsub.add_parser("collect", help="closed-loop MPCC laps with the true eta(mu): the states to label")
    c.add_argument("--out", type=arg.output_folder, required=True, help="folder for states.parquet and manifest.json")
    c.add_argument("--scenario", default="single-surface", help="built-in name or TOML file (its surface is replaced)")
    c.add_argument("--mu", type=arg.friction, nargs="+", help="frictions in (0, 2] (default 0.5 0.6 ... 1.2)")
    c.add_argument("--track", help="track name or CSV path (replaces the scenario's)")
    c.add_argument("--scale", type=arg.positive, help="track scale (replaces the scenario's)")
    c.add_argument("--laps", type=arg.count, default=1)
    c.add_argument("--every", type=arg.count, default=2, help="keep every K-th control step (default 2: 0.1 s)")
    c.add_argument("--solver", choices=SOLVERS, default=SOLVER)
    c.add_argument("--quiet", action="store_true", help="no progress bar")
    g = lsub.add_parser("generate", help="Algorithm 1 at every planned state (resumable)")
    g.add_argument("states", help="folder written by `admpcc labels collect`")
    g.add_argument("--out", type=arg.output_folder, required=True, help="label set folder (parts/ and manifest.json)")
    g.add_argument("--stride", type=arg.count, default=1, help="label every K-th state")
    g.add_argument("--limit", type=arg.count, help="label the first N planned states only")
    g.add_argument("--H", type=arg.count, default=H, help="closed-loop horizon, steps")
    g.add_argument("--iters", type=arg.count, default=ITERS, help="rollouts of Algorithm 1")
    g.add_argument("--solver", choices=SOLVERS, default=SOLVER)
    g.add_argument("--no-validate", action="store_true", help="skip the validation rollouts")
    g.add_argument("--executor", choices=EXECUTORS, default="serial", help="serial (default) or dask")
    g.add_argument("--workers", type=arg.count, help="local Dask workers (default: one per core)")
    g.add_argument("--scheduler", help="address of a running Dask scheduler (tcp://host:8786)")
    g.add_argument("--slurm", help="TOML file with a [slurm] table: run on SLURM through dask-jobqueue")
    g.add_argument("--part-rows", type=arg.count, default=25, help="rows per part file")
    g.add_argument("--quiet", action="store_true", help="no progress bar")
    f = lsub.add_parser("plot", help="the labels' q over theta per friction, as a PNG")
    f.add_argument("labels")
    f.add_argument("--out", type=arg.output_file, required=True, help="PNG path")
    i = lsub.add_parser("info", help="rows, failures, frictions, time of a label set")
    i.add_argument("labels")
    i.add_argument("--json", action="store_true")
    labels.set_defaults(func=main)


def main(args) -> int:
    from .pipeline import generate, info
    from .settings import LabelError, LabelSettings
    from .states import PAPER_MUS, collect, format_collect

    try:
        if args.labels_cmd == "collect":
            manifest = collect(args.out, args.scenario, args.mu or PAPER_MUS, args.laps, args.every, args.solver,
                               progress=not args.quiet, track=args.track, scale=args.scale)
            print(format_collect(manifest))
            return 0
        if args.labels_cmd == "generate":
            settings = LabelSettings(H=args.H, iters=args.iters, solver=args.solver, validate=not args.no_validate)
            result = generate(args.states, args.out, settings=settings, stride=args.stride, limit=args.limit,
                              executor=args.executor, workers=args.workers, scheduler=args.scheduler,
                              slurm=args.slurm, part_rows=args.part_rows, progress=not args.quiet)
        elif args.labels_cmd == "plot":
            from ..plots import labels_png
            from .store import LabelStore

            table = LabelStore(args.labels).table()
            if table is None:
                raise LabelError(f"{args.labels}: no labels yet")
            print(labels_png(table.to_pylist(), args.out, title=f"Diff-MPCC labels: {args.labels}"))
            return 0
        else:
            result = info(args.labels)
    except (LabelError, LookupError, ValueError, OSError) as e:
        print(f"admpcc labels {args.labels_cmd}: {e}", file=sys.stderr)
        return 2
    print(json.dumps(result, indent=2) if args.labels_cmd == "generate" or args.json else format_info(result))
    return 0


def format_info(r: dict) -> str:
    return (f"{r['rows']} labels ({r['ok']} ok, {r['failed']} failed) at mu {', '.join(f'{m:g}' for m in r['mu'])}; "
            f"{r['seconds_total'] / 3600:.2f} label-hours, {r['wall_hours']:.2f} h of runs; "
            + ("complete" if r["complete"] else f"{r['unique_ids']} of {r['planned']} planned ids"))
