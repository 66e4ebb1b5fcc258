"""The ``admpcc`` command line: ``race``, ``tracks``, ``mhe``, ``diff``, ``labels``, ``paiml``,
``reproduce``, ``sweep``, ``bench``, ``log``, ``report``.

Each sub-command imports what it needs only when it runs, so ``admpcc tracks list`` does not pay
for CasADi.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path

from . import cli_args as arg
from .defaults import GRIPS, MHE_NAMED, MHE_PRIORS


def _cmd_bench(args) -> int:
    from . import _sim

    try:  # before minutes of benchmark
        simd = _sim.simd()
    except ValueError as e:
        print(f"admpcc bench: {e}", file=sys.stderr)
        return 2
    try:  # the track is looked up first (bench.sim: when its module loads)
        module = importlib.import_module(f"admpcc.bench.{args.what}")
        # The path that ran, so that results of ADMPCC_SIMD's paths can be told apart.
        result = {**module.run(), "simd": simd}
    except (LookupError, OSError) as e:
        print(f"admpcc bench: {e}", file=sys.stderr)
        return 2
    print(json.dumps(result, indent=2) if args.json else f"{module.format_table(result)}\nSIMD path: {simd}")
    return 0


def _cmd_tracks(args) -> int:
    from . import tracks

    try:
        if args.action == "list":
            for entry in tracks.list_tracks():
                print(f"{entry.name:<16} {entry.source:<8} {entry.path}")
        elif args.action == "fetch":
            print(tracks.fetch_track(args.name, base_url=args.url))
        elif args.action == "check":
            return _check_tracks(args, tracks)
        else:
            return _show_track(args, tracks)
    except (LookupError, RuntimeError, ValueError, OSError) as e:
        print(f"admpcc tracks {args.action}: {e}", file=sys.stderr)
        return 2
    return 0


def _show_track(args, tracks) -> int:
    from ._sim import Track
    from .scenarios import load_scenario

    path = tracks.resolve_track(args.name)
    zones, default_mu, half_width, scale = (), None, None, args.scale
    if args.scenario:
        s = load_scenario(args.scenario)
        scale = args.scale if args.scale != 1.0 else s.scale
        length = Track.from_csv(path, scale=scale).length
        zones, default_mu, half_width = s.zones_m(length), s.mu, s.half_width
    out = Path(args.out or f"{Path(path).stem}.png")
    tracks.plot_track(path, out, scale=scale, half_width=half_width, zones=zones, default_mu=default_mu)
    print(out)
    return 0


def _check_tracks(args, tracks) -> int:
    from ._sim import Track
    from .model import ReferencePath, VehicleParams
    from .model.line import drivability

    names = [n.strip() for a in args.names for n in a.split(",") if n.strip()]
    paths = [tracks.resolve_track(name) for name in names]  # every name, before the table starts
    print("| track | centre line R_min (at) | driving line R_min (at) | at the edge R_min | verdict |")
    print("|---|---|---|---|---|")
    bad = 0
    for name, path in zip(names, paths):
        track = Track.from_csv(path, scale=args.scale)
        d = drivability(ReferencePath.from_export(track.export(), half_width=args.half_width), VehicleParams())
        verdict = ("drivable" if d["drivable"] else "tighter than the car inside the MPCC's margin"
                   if d["drivable_at_edge"] else "cannot be driven: no line inside the corridor turns wide enough")
        bad += not d["drivable_at_edge"]
        print(f"| {name} | {d['centre'][0]:.2f} m ({d['centre'][1]:.0f} m) | {d['line'][0]:.2f} m "
              f"({d['line'][1]:.0f} m) | {d['edge'][0]:.2f} m | {verdict} |")
    print(f"turning radius at full lock: {d['turning_radius_m']:.2f} m")
    return 1 if bad else 0


def _cmd_mhe(args) -> int:
    from .estimation import identification as check

    result = check.check(json=args.json, prior=args.prior, settings=args.settings)
    print(json.dumps(result, indent=2) if args.json else check.format_check(result))
    return 0 if result["passed"] else 1


def _cmd_diff(args) -> int:
    from .diff import check as diff_check

    try:
        if args.diff_cmd == "check":
            result = diff_check.check(json=args.json)
        else:
            result = diff_check.optimize_at(mu=args.mu, theta=args.theta, H=args.H, n_iter=args.iters)
    # The paper track not found, --theta beyond its lap; RuntimeError: the MPCC crashed on the way
    # to the state, or Algorithm 1's first rollout could not be solved there.
    except (LookupError, ValueError, RuntimeError) as e:
        print(f"admpcc diff {args.diff_cmd}: {e}", file=sys.stderr)
        return 2
    if args.diff_cmd == "optimize":
        print(diff_check.format_optimization(result))
        return 0
    print(json.dumps(result, indent=2) if args.json else diff_check.format_check(result))
    return 0 if result["passed"] else 1


def _cmd_race(args) -> int:
    from . import race

    return race.main(args)


def _cmd_log(args) -> int:
    from .runlog import export_csv, format_info, read_log

    try:
        log = read_log(args.file)
        if not log.counts:  # read_log keeps what a run killed at its start left: here, nothing to show
            raise ValueError(f"{args.file}: no messages (an empty file, or a log cut off before its first)")
        if args.action == "info":
            print(format_info(log))
        else:
            print(f"{export_csv(log, args.csv)}: {log.n_steps} steps")
    except (OSError, ValueError) as e:
        print(f"admpcc log {args.action}: {e}", file=sys.stderr)
        return 2
    return 0


def _cmd_report(args) -> int:
    from .report import write_report

    try:
        print(write_report(args.dirs, args.out, lap=args.lap))
    except (ValueError, OSError) as e:  # ValueError: a ReportError, or a run.mcap that is no log
        print(f"admpcc report: {e}", file=sys.stderr)
        return 2
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="admpcc", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    race = sub.add_parser("race", help="closed-loop race of one controller on a scenario")
    race.add_argument("--controller", default="mpcc", choices=["mpcc", "a-mpcc", "diff-mpcc", "ad-mpcc", "oracle"])
    race.add_argument("--model", help="PaIML model folder of diff-mpcc and ad-mpcc (default: the paper model "
                      "on its track, the any-track model elsewhere)")
    race.add_argument("--scenario", default="quick", help="built-in name (quick, kart-multi, single-surface, "
                      "multi-surface, multi-surface-10) or a TOML file")
    race.add_argument("--track", help="track name or CSV path (overrides the scenario's)")
    race.add_argument("--scale", type=arg.positive, help="track scale (overrides the scenario's)")
    race.add_argument("--laps", type=arg.count, help="laps to drive (overrides the scenario's)")
    race.add_argument("--solver", choices=["ipopt", "fatrop"], help="MPCC solver (overrides the scenario's)")
    race.add_argument("--grip", choices=GRIPS,
                      help="a-mpcc/ad-mpcc: plan with a friction map learned while driving (overrides the scenario's)")
    race.add_argument("--out", type=arg.output_folder, default="runs/latest",
                      help="output folder (summary.json, run.mcap, plots)")
    race.add_argument("--quiet", action="store_true", help="no progress bar")
    race.add_argument("--realtime", action="store_true",
                      help="run the plant against the wall clock, one control period per dt, as on a car")
    race.set_defaults(func=_cmd_race)

    tr = sub.add_parser("tracks", help="list, show or fetch tracks")
    tsub = tr.add_subparsers(dest="action", required=True)
    tsub.add_parser("list", help="tracks found on the search path")
    show = tsub.add_parser("show", help="plot a track to a PNG")
    show.add_argument("name")
    show.add_argument("--scale", type=arg.positive, default=1.0)
    show.add_argument("--scenario", help="draw this scenario's surface zones and half width")
    show.add_argument("--out", type=arg.output_file, help="PNG path (default NAME.png)")
    fetch = tsub.add_parser("fetch", help="download a circuit of the TUM FTM racetrack database")
    fetch.add_argument("name")
    fetch.add_argument("--url", type=arg.url, help="base URL (default: $ADMPCC_TRACKS_URL or the public database)")
    tcheck = tsub.add_parser("check", help="can the car drive round every corner inside the corridor?")
    tcheck.add_argument("names", nargs="+", type=arg.names,
                        help="track names or CSV paths (space- or comma-separated)")
    tcheck.add_argument("--scale", type=arg.positive, default=1.0)
    tcheck.add_argument("--half-width", type=arg.positive, default=None,
                        help="metres from the centre line to either edge (default: the CSV's widths)")
    tr.set_defaults(func=_cmd_tracks)

    mhe = sub.add_parser("mhe", help="moving horizon estimator tools")
    msub = mhe.add_subparsers(dest="mhe_cmd", required=True)
    check = msub.add_parser("check", help="identification cases of SPEC §4 on the Rust plant")
    check.add_argument("--json", action="store_true", help="print the result as JSON")
    check.add_argument("--prior", choices=[p for p in MHE_PRIORS if p != "map"], default="paper",
                       help="the MHE's prior centre: eta_gt (the paper's) or the last identified estimate")
    check.add_argument("--settings", choices=["paper", *MHE_NAMED], default="paper",
                       help="(T, c, sigma) of every case: SPEC §4's for each case (paper), or the "
                            "single- or multi-surface ones for all")
    check.set_defaults(func=_cmd_mhe)

    diff = sub.add_parser("diff", help="differentiable MPCC (Algorithm 1) tools")
    dsub = diff.add_subparsers(dest="diff_cmd", required=True)
    dcheck = dsub.add_parser("check", help="finite-difference checks of the sensitivities and of dl/dq")
    dcheck.add_argument("--json", action="store_true", help="print the result as JSON")
    dopt = dsub.add_parser("optimize", help="Algorithm 1 at one state of the paper track")
    dopt.add_argument("--mu", type=arg.friction, default=1.2, help="peak friction of the model's eta, in (0, 2]")
    dopt.add_argument("--theta", type=arg.non_negative, default=100.0,
                      help="progress of the state on the lap, m (from 0 to the lap's length)")
    dopt.add_argument("--H", type=arg.count, default=100, help="closed-loop horizon")
    dopt.add_argument("--iters", type=arg.count, default=10, help="gradient iterations")
    diff.set_defaults(func=_cmd_diff)

    from .bench import NAMES as BENCHMARKS
    from .labels.cli import add_parser as add_labels
    from .reproduce.cli import add_parser as add_reproduce
    from .sweep.cli import add_parser as add_sweep
    from .tune.cli import add_parser as add_tune
    from .training.cli import add_parser as add_paiml

    add_labels(sub)
    add_paiml(sub)
    add_reproduce(sub)
    add_sweep(sub)
    add_tune(sub)

    bench = sub.add_parser("bench", help="benchmarks (printing ratios measured side by side)")
    bench.add_argument("what", choices=BENCHMARKS)
    bench.add_argument("--json", action="store_true", help="print the result as JSON")
    bench.set_defaults(func=_cmd_bench)

    log = sub.add_parser("log", help="inspect or export a race's MCAP log")
    lsub = log.add_subparsers(dest="action", required=True)
    info = lsub.add_parser("info", help="channels, message counts, duration")
    info.add_argument("file")
    export = lsub.add_parser("export", help="one CSV row per control step")
    export.add_argument("file")
    export.add_argument("--csv", type=arg.output_file, required=True, help="CSV path to write")
    log.set_defaults(func=_cmd_log)

    report = sub.add_parser("report", help="compare race folders: markdown table and overlay plots")
    report.add_argument("dirs", nargs="+", help="folders written by `admpcc race --out`")
    report.add_argument("--out", type=arg.output_folder, default="runs/report",
                        help="folder for report.md and its figures")
    report.add_argument("--lap", type=arg.count, help="only this lap (1-based) in the figures, as the paper's ninth")
    report.set_defaults(func=_cmd_report)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
