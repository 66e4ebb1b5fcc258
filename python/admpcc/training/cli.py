"""``admpcc paiml train``."""

from __future__ import annotations

import sys

from .. import cli_args as arg
from ..defaults import DEPTH, LEARNING_RATE, TREES


def add_parser(sub) -> None:
    paiml = sub.add_parser("paiml", help="PaIML: learn the MPCC weights from Diff-MPCC labels")
    psub = paiml.add_subparsers(dest="paiml_cmd", required=True)
    t = psub.add_parser("train", help="train one XGBoost regressor of log q per weight, with validation")
    t.add_argument("labels", nargs="+", help="label set folders (admpcc labels generate)")
    t.add_argument("--out", type=arg.output_folder, required=True,
                   help="model folder to write (UBJ boosters and paiml.json)")
    t.add_argument("--trees", type=arg.count, default=TREES)
    t.add_argument("--depth", type=arg.count, default=DEPTH)
    t.add_argument("--learning-rate", type=arg.share, default=LEARNING_RATE, help="in (0, 1]")
    t.add_argument("--include-invalid", action="store_true",
                   help="also train on labels whose q crashed or lost progress in the validation rollouts")
    t.add_argument("--seed", type=arg.natural, default=0)
    t.add_argument("--features", default="paper", choices=["paper", "preview"],
                   help="feature set: the paper's (with theta, for its track only) or the road ahead (any track)")
    paiml.set_defaults(func=main)


def main(args) -> int:
    from ..labels.settings import LabelError
    from .train import format_metrics, train

    try:
        model = train(args.labels, args.out, trees=args.trees, depth=args.depth, learning_rate=args.learning_rate,
                      include_invalid=args.include_invalid, feature_set=args.features, seed=args.seed)
    except (LabelError, LookupError, OSError, ValueError) as e:  # LookupError: the labels' track
        print(f"admpcc paiml train: {e}", file=sys.stderr)
        return 2
    print(format_metrics(model.sidecar))
    print(f"wrote {args.out}")
    return 0
