"""`conplan train`: one variant of the constrained planner on the bundled (or your) scenario families."""

from __future__ import annotations

import argparse
from pathlib import Path

from eval import cli_args


def _cmd_train(args: argparse.Namespace) -> int:
    from planner.train import train_from_cli
    from sumo_scenarios.outdir import check_output_dir

    check_output_dir(args.out, RUN_FILES, what="training run", replaces=False)  # --resume's last.pt is its own
    overrides = {"scenario_cache": args.cache, "progress": not args.quiet}
    if args.samples_cache is not None:
        overrides["cache_dir"] = str(args.samples_cache)
    for name in ("batch_size", "learning_rate", "threads", "resume", "ego_history_dropout"):
        value = getattr(args, name)
        if value is not None:
            overrides[name] = str(value) if isinstance(value, Path) else value
    best = train_from_cli(args.variant, args.seed, args.data, args.epochs, args.out, **overrides)
    print(f"best checkpoint: {best}")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from planner.checkpoint import file_hash, release_checkpoint

    out = release_checkpoint(args.src, args.dst)
    print(f"{out}: {out.stat().st_size / 1024:.0f} KiB, sha256 {file_hash(out)}")
    return 0


RUN_FILES = ("best.pt", "last.pt", "metrics.csv", "tensorboard", "samples", ".*.partial")
"""What `train` writes into its run directory (planner.train); it refuses one that holds anything else."""


def register(sub) -> None:
    from planner.variants import VARIANTS

    train = sub.add_parser("train", help="train a planner variant on scenario families")
    train.add_argument("--variant", choices=tuple(VARIANTS), required=True)
    train.add_argument("--seed", type=cli_args.seed, default=0)
    train.add_argument("--data", required=True, help="comma-separated families, e.g. ind,trafficjams")
    train.add_argument("--epochs", type=cli_args.at_least(1), default=70)
    train.add_argument("--out", type=cli_args.output_dir, required=True,
                       help="run directory (checkpoints, CSV and TensorBoard logs)")
    train.add_argument("--batch-size", type=cli_args.at_least(1), default=None)
    train.add_argument("--learning-rate", type=cli_args.positive, default=None)
    train.add_argument("--threads", type=cli_args.at_least(1), default=None, help="torch threads (default 2)")
    train.add_argument("--ego-history-dropout", type=float, default=None,
                       help="share of training scenes without the ego's past motion (ChauffeurNet; default 0)")
    train.add_argument("--samples-cache", type=Path, default=None,
                       help="folder of vectorised samples, shared between runs (default <out>/samples)")
    train.add_argument("--resume", type=cli_args.existing_file, default=None, help="a last.pt to continue from")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(func=_cmd_train)

    export = sub.add_parser("export-checkpoint", help="copy a checkpoint without its optimiser state, for release")
    export.add_argument("src", type=cli_args.existing_file)
    export.add_argument("dst", type=cli_args.output_file(".pt"))
    export.set_defaults(func=_cmd_export)
