"""``admpcc tune run`` and ``admpcc tune info``."""

from __future__ import annotations

import sys
from pathlib import Path

from .. import cli_args as arg
from ..defaults import RACE_TIMEOUT_S
from ..executors import EXECUTORS


def add_parser(sub) -> None:
    p = sub.add_parser("tune", help="the best constant weights of mpcc or a-mpcc, by Bayesian optimisation over races")
    tsub = p.add_subparsers(dest="tune_cmd", required=True)
    r = tsub.add_parser("run", help="run or continue a study (resumable; several processes may share one)")
    r.add_argument("--controller", choices=["mpcc", "a-mpcc"], required=True)
    r.add_argument("--scenarios", nargs="*", default=[], help="built-in names or TOML files, each raced per trial")
    r.add_argument("--layouts", type=arg.natural, default=0,
                   help="also race this many seeded zone layouts of --layout-scenario per trial")
    r.add_argument("--layout-scenario", default="multi-surface", help="scenario whose zones the layouts replace")
    r.add_argument("--layout-seed", type=arg.natural, default=None,
                   help="seed of the first layout (default 1000: reproduce reports on 0 .. 19)")
    r.add_argument("--trials", type=arg.count, required=True, help="completed trials the study should hold")
    r.add_argument("--solver", choices=["fatrop", "ipopt"], default="fatrop")
    r.add_argument("--seed", type=arg.natural, default=0, help="seed of the TPE sampler")
    r.add_argument("--out", type=arg.output_folder, required=True,
                   help="folder of the study: study.db, races/, best.toml, study.json, trials.png")
    r.add_argument("--storage", help="Optuna storage URL (default: sqlite:///OUT/study.db)")
    r.add_argument("--executor", choices=EXECUTORS, default="serial", help="where a trial's races run")
    r.add_argument("--workers", type=arg.count, help="local Dask workers (default: one per core)")
    r.add_argument("--scheduler", help="address of a running Dask scheduler")
    r.add_argument("--slurm", help="TOML file with a [slurm] table")
    r.add_argument("--race-timeout", type=arg.non_negative, default=RACE_TIMEOUT_S, metavar="S",
                   help=f"stop a race after S seconds of wall time per lap (default {RACE_TIMEOUT_S:.0f}; 0: no limit)")
    r.add_argument("--quiet", action="store_true", help="no line per trial")
    r.set_defaults(func=run)
    i = tsub.add_parser("info", help="a study's best parameters, trial count, convergence and Pareto front")
    i.add_argument("out", help="the folder of `admpcc tune run --out`")
    i.set_defaults(func=show)


def run(args) -> int:
    from ..executors import ExecutorError
    from .result import format_info, write_result
    from .study import LAYOUT_SEED, StudySpec, TuneError, run_study

    spec = StudySpec(args.controller, tuple(args.scenarios), args.trials, args.solver, args.layouts,
                     args.layout_scenario, LAYOUT_SEED if args.layout_seed is None else args.layout_seed, args.seed)
    storage = args.storage or f"sqlite:///{(Path(args.out) / 'study.db').resolve()}"
    try:
        study = run_study(spec, args.out, storage, args.executor, args.workers, args.scheduler, args.slurm,
                          args.race_timeout or None, progress=not args.quiet)
        summary = write_result(study, spec, args.out, storage)
    except (TuneError, ExecutorError, LookupError, ValueError, OSError) as e:
        print(f"admpcc tune run: {e}", file=sys.stderr)
        return 2
    print(format_info(summary))
    return 0


def show(args) -> int:
    from .result import format_info, info

    try:
        print(format_info(info(args.out)))
    except (ValueError, OSError) as e:
        print(f"admpcc tune info: {e}", file=sys.stderr)
        return 2
    return 0
