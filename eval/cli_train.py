"""`conplan train`: one variant of the constrained planner on the bundled (or your) scenario families."""

from __future__ import annotations

import argparse
from pathlib import Path


def _cmd_train(args: argparse.Namespace) -> int:
    from planner.train import train_from_cli

    overrides = {"scenario_cache": args.cache, "progress": not args.quiet}
    if args.samples_cache is not None:
        overrides["cache_dir"] = str(args.samples_cache)
    for name in ("batch_size", "learning_rate", "threads", "resume", "ego_history_dropout"):
        value = getattr(args, name)
        if value is not None:
            overrides[name] = value
    best = train_from_cli(args.variant, args.seed, args.data, args.epochs, args.out, **overrides)
    print(f"best checkpoint: {best}")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from planner.checkpoint import file_hash, release_checkpoint

    out = release_checkpoint(args.src, args.dst)
    print(f"{out}: {out.stat().st_size / 1024:.0f} KiB, sha256 {file_hash(out)}")
    return 0


def register(sub) -> None:
    from planner.variants import VARIANTS

    train = sub.add_parser("train", help="train a planner variant on scenario families")
    train.add_argument("--variant", choices=tuple(VARIANTS), required=True)
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--data", required=True, help="comma-separated families, e.g. ind,trafficjams")
    train.add_argument("--epochs", type=int, default=70)
    train.add_argument("--out", type=Path, required=True, help="run directory (checkpoints, CSV and TensorBoard logs)")
    train.add_argument("--batch-size", type=int, default=None)
    train.add_argument("--learning-rate", type=float, default=None)
    train.add_argument("--threads", type=int, default=None, help="torch threads (default 2)")
    train.add_argument("--ego-history-dropout", type=float, default=None,
                       help="share of training scenes without the ego's past motion (ChauffeurNet; default 0)")
    train.add_argument("--samples-cache", type=Path, default=None,
                       help="folder of vectorised samples, shared between runs (default <out>/samples)")
    train.add_argument("--resume", default=None, help="a last.pt to continue from")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(func=_cmd_train)

    export = sub.add_parser("export-checkpoint", help="copy a checkpoint without its optimiser state, for release")
    export.add_argument("src", type=Path)
    export.add_argument("dst", type=Path)
    export.set_defaults(func=_cmd_export)
