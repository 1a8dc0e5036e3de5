"""`conplan train`, `revalidate`, `export-checkpoint` and `diagnose`: the learned planner's commands."""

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
    for name in ("batch_size", "learning_rate", "threads", "resume", "ego_history_dropout", "labels",
                 "closed_loop_every_epochs"):
        value = getattr(args, name)
        if value is not None:
            overrides[name] = str(value) if isinstance(value, Path) else value
    if args.no_oversample:
        overrides["oversample"] = False
    if args.onpolicy_epochs or args.onpolicy_share is not None:
        from dataclasses import replace

        from planner.onpolicy import OnPolicyConfig

        onpolicy = OnPolicyConfig(epochs=tuple(args.onpolicy_epochs))
        if args.onpolicy_share is not None:
            onpolicy = replace(onpolicy, share=args.onpolicy_share)
        overrides["onpolicy"] = onpolicy
    if args.loss_weight:
        from dataclasses import replace

        from planner.losses import LossWeights

        overrides["loss"] = replace(LossWeights(), **dict(args.loss_weight))
    if args.model_option:
        from dataclasses import replace

        from planner.model import ModelConfig

        overrides["model"] = replace(ModelConfig(), **dict(args.model_option))
    if (args.recovery_fraction is not None or args.recovery_speed is not None or args.obstacle_fraction is not None
            or args.follow_candidate or args.speed_catch_up is not None or args.speed_ramp is not None):
        from dataclasses import replace

        from planner.dataset import DataConfig

        data = DataConfig()
        if args.follow_candidate:
            data = replace(data, vectorize=replace(data.vectorize, follow_candidate=True))
        recovery, obstacles = data.recovery, data.obstacles
        if args.recovery_fraction is not None:
            recovery = replace(recovery, fraction=args.recovery_fraction)
        if args.recovery_speed is not None:
            recovery = replace(recovery, max_speed_change_mps=args.recovery_speed)
        if args.speed_catch_up is not None:
            recovery = replace(recovery, speed_catch_up_s=args.speed_catch_up)
        if args.speed_ramp is not None:
            recovery = replace(recovery, speed_ramp_s=args.speed_ramp)
        if args.obstacle_fraction is not None:
            obstacles = replace(obstacles, fraction=args.obstacle_fraction)
        overrides["data_config"] = replace(data, recovery=recovery, obstacles=obstacles)
    closed_loop = None
    if args.closed_loop != "none":
        from eval.closed_loop_validation import ClosedLoopValidation

        closed_loop = ClosedLoopValidation(args.closed_loop, workers=args.closed_loop_workers, cache=args.cache)
    best = train_from_cli(args.variant, args.seed, args.data, args.epochs, args.out, closed_loop, **overrides)
    print(f"best checkpoint: {best}")
    return 0


def _cmd_revalidate(args: argparse.Namespace) -> int:
    from eval.closed_loop_validation import ClosedLoopValidation
    from planner.train import revalidate

    best = revalidate(args.run, ClosedLoopValidation(args.closed_loop, workers=args.closed_loop_workers, cache=args.cache))
    print(f"best checkpoint: {best}")
    return 0


def epoch_list(text: str) -> tuple[int, ...]:
    """``2,4,6``: comma-separated epochs, each at least 1."""
    try:
        epochs = tuple(int(t) for t in text.split(",") if t.strip())
    except ValueError:
        epochs = ()
    if not epochs or min(epochs) < 1:
        raise argparse.ArgumentTypeError(f"expected comma-separated epochs of at least 1, e.g. 2,4,6, got {text!r}")
    return epochs


def loss_weight(text: str) -> tuple[str, float]:
    """``TERM=W``: a field of LossWeights and a weight of at least 0."""
    from dataclasses import fields

    from planner.losses import LossWeights

    names = [f.name for f in fields(LossWeights)]
    name, sep, value = text.partition("=")
    if not sep or name.strip() not in names:
        raise argparse.ArgumentTypeError(f"expected TERM=WEIGHT with TERM one of {', '.join(names)}, got {text!r}")
    return name.strip(), cli_args.non_negative(value)


def model_option(text: str) -> tuple[str, object]:
    """``FIELD=VALUE``: a boolean, integer, float or string field of ModelConfig, its value parsed
    to the field's type (booleans as true/false)."""
    from dataclasses import fields, replace

    from planner.model import ModelConfig

    kinds = {f.name: type(getattr(ModelConfig(), f.name)) for f in fields(ModelConfig)}
    kinds = {k: v for k, v in kinds.items() if v in (bool, int, float, str)}
    name, sep, value = (part.strip() for part in text.partition("="))
    if not sep or name not in kinds:
        raise argparse.ArgumentTypeError(f"expected FIELD=VALUE with FIELD one of {', '.join(kinds)}, got {text!r}")
    kind = kinds[name]
    if kind is bool and value.lower() not in ("true", "false"):
        raise argparse.ArgumentTypeError(f"{name} takes true or false, got {value!r}")
    try:
        parsed = value.lower() == "true" if kind is bool else kind(value)
        replace(ModelConfig(), **{name: parsed})
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{name}={value!r}: {exc}") from None
    return name, parsed


def _cmd_export(args: argparse.Namespace) -> int:
    from planner.checkpoint import file_hash, release_checkpoint

    out = release_checkpoint(args.src, args.dst)
    print(f"{out}: {out.stat().st_size / 1024:.0f} KiB, sha256 {file_hash(out)}")
    return 0


def _cmd_diagnose(args: argparse.Namespace) -> int:
    from eval.diagnose import diagnose, diagnosis_table, write_json
    from planner.checkpoint import shipped_checkpoints

    paths = {str(p): p for p in args.checkpoint} or {name: p for name, p in shipped_checkpoints().items()}
    cache = str(args.cache) if args.cache is not None else None
    results = {name: diagnose(path, args.scenarios, args.closed_loop, cache, not args.no_recovery)
               for name, path in paths.items()}
    print(diagnosis_table(results))
    if args.json is not None:
        write_json(results, args.json)
        print(f"written to {args.json}")
    return 0


RUN_FILES = ("best.pt", "best_open_loop.pt", "last.pt", "epoch-*.pt", "onpolicy-e*.npz", "metrics.csv", "tensorboard",
             "samples", "finished", ".*.partial")
"""What `train` writes into its run directory (planner.train; `finished` once it is done); it refuses
one that holds anything else."""


def register(sub) -> None:
    from eval.closed_loop_validation import DEFAULT_SCENARIOS
    from eval.diagnose import DEFAULT_CLOSED_LOOP as DIAGNOSE_CLOSED_LOOP
    from eval.diagnose import DEFAULT_SCENARIOS as DIAGNOSE_SCENARIOS
    from planner.labels import LABEL_SCHEMES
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
    train.add_argument("--labels", choices=LABEL_SCHEMES, default=None,
                       help="constraint labels: 'all' (every safe candidate a 1, the default) or 'paper' "
                            "(only the candidate nearest the log)")
    train.add_argument("--no-oversample", action="store_true",
                       help="draw every sample equally often (default: departures x4, turns x2)")
    train.add_argument("--loss-weight", type=loss_weight, action="append", default=[], metavar="TERM=W",
                       help="a loss term's weight, repeatable (the fields of planner.losses.LossWeights, "
                            "e.g. target_reach=1.0)")
    train.add_argument("--model-option", type=model_option, action="append", default=[], metavar="FIELD=VALUE",
                       help="a field of planner.model.ModelConfig, repeatable (e.g. basis_from_controls=false)")
    train.add_argument("--recovery-fraction", type=cli_args.fraction, default=None,
                       help="share of moving samples that get a perturbed copy with a way back (default 0.5; 0 = off)")
    train.add_argument("--recovery-speed", type=cli_args.non_negative, default=None, metavar="MPS",
                       help="recovery samples also this much faster or slower than the log (m/s; default 3; 0 = off)")
    train.add_argument("--speed-catch-up", type=cli_args.non_negative, default=None, metavar="S",
                       help="the speed-perturbed recovery samples' target makes up the distance gained or lost, "
                            "back on the logged positions after S seconds (default 0: the logged speed only)")
    train.add_argument("--speed-ramp", type=cli_args.non_negative, default=None, metavar="S",
                       help="the speed-perturbed recovery samples' history changes speed over its last S seconds, so "
                            "that the car also brakes or accelerates differently from its log now (default 0: smoothly "
                            "over the whole history, the log's acceleration now)")
    train.add_argument("--obstacle-fraction", type=cli_args.fraction, default=None,
                       help="share of moving samples that get a copy with a car standing in the ego's way and "
                            "the stop behind it as the target (default 0.5; 0 = off)")
    train.add_argument("--follow-candidate", action="store_true",
                       help="put a route-following candidate (IDM along the route, planner.stops) beside the stop "
                            "candidates, in training and in the checkpoint's planner")
    train.add_argument("--onpolicy-epochs", type=epoch_list, default=(), metavar="E,E,...",
                       help="after these epochs (1-based) the model drives the training scenarios under log "
                            "replay and c also trains on the states it reached (planner.onpolicy; default: off)")
    train.add_argument("--onpolicy-share", type=cli_args.non_negative, default=None,
                       help="on-policy batches per epoch as a share of the logged ones (default 0.25)")
    train.add_argument("--closed-loop", default=DEFAULT_SCENARIOS, metavar="SELECTION",
                       help=f"validation scenarios the checkpoints drive (default {DEFAULT_SCENARIOS}; 'none' = off)")
    train.add_argument("--closed-loop-every-epochs", type=cli_args.at_least(1), default=None,
                       help="epochs between closed-loop validations (default 2, and after the last)")
    train.add_argument("--closed-loop-workers", type=cli_args.at_least(1), default=2)
    train.add_argument("--samples-cache", type=Path, default=None,
                       help="folder of vectorised samples, shared between runs (default <out>/samples)")
    train.add_argument("--resume", type=cli_args.existing_file, default=None, help="a last.pt to continue from")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(func=_cmd_train)

    reval = sub.add_parser("revalidate", help="drive a run's epoch checkpoints again and choose its best.pt anew")
    reval.add_argument("run", type=Path, help="a training run's folder (its epoch-*.pt)")
    reval.add_argument("--closed-loop", default=DEFAULT_SCENARIOS, metavar="SELECTION",
                       help=f"validation scenarios the checkpoints drive (default {DEFAULT_SCENARIOS})")
    reval.add_argument("--closed-loop-workers", type=cli_args.at_least(1), default=2)
    reval.set_defaults(func=_cmd_revalidate)

    diag = sub.add_parser("diagnose", help="the figures that tell whether a checkpoint can drive (docs/planner.md)")
    diag.add_argument("--checkpoint", type=cli_args.existing_file, action="append", default=[],
                      help="a checkpoint (repeatable; default: every shipped one)")
    diag.add_argument("--scenarios", default=DIAGNOSE_SCENARIOS, help=f"logged scenes (default {DIAGNOSE_SCENARIOS})")
    diag.add_argument("--closed-loop", default=DIAGNOSE_CLOSED_LOOP, metavar="SELECTION",
                      help=f"replay episodes for the closed-loop AUROC (default {DIAGNOSE_CLOSED_LOOP}; 'none' = skip)")
    diag.add_argument("--json", type=cli_args.output_file(".json"), default=None, help="also write the figures here")
    diag.add_argument("--no-recovery", action="store_true",
                      help="leave out the perturbed plans and drives (most of the time): the biases of many checkpoints")
    diag.set_defaults(func=_cmd_diagnose)

    export = sub.add_parser("export-checkpoint", help="copy a checkpoint without its optimiser state, for release")
    export.add_argument("src", type=cli_args.existing_file)
    export.add_argument("dst", type=cli_args.output_file(".pt"))
    export.set_defaults(func=_cmd_export)
