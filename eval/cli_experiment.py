"""`conplan experiment`: the paper's experiment on the trained (or shipped) checkpoints, into docs/results.md."""

from __future__ import annotations

import argparse
from pathlib import Path

from eval import cli_args


def _cmd_experiment(args: argparse.Namespace) -> int:
    from eval.experiment import ABLATION_RUNS, ExperimentConfig, run_experiment
    from sumo_scenarios.outdir import check_output_dir

    check_output_dir(args.out, EXPERIMENT_FILES, what="experiment", inputs=(args.runs,), replaces=False)
    config = ExperimentConfig(runs_dir=str(args.runs), out_dir=str(args.out), doc=None if args.no_doc else str(args.doc),
                              per_dataset=args.per_dataset, workers=args.workers, figure_scenes=args.figure_scenes,
                              replan_period_s=args.replan_period,
                              ablation_runs=ABLATION_RUNS if args.ablation_runs is None else tuple(d for d in args.ablation_runs if d),
                              ablation_per_dataset=args.ablation_per_dataset,
                              cache=str(args.cache) if args.cache is not None else None)
    print(f"results written to {run_experiment(config)}")
    return 0


EXPERIMENT_FILES = ("episodes", "ablation-*", "samples", "img", "experiment.json", "results.md", ".*.tmp")
"""What `experiment` writes into its --out (eval.experiment); it refuses one that holds anything else."""


def register(sub) -> None:
    ex = sub.add_parser("experiment", help="the paper's experiment: every checkpoint and the rule-based planners "
                        "on the test splits, both traffic modes; tables, goals and figures into docs/results.md")
    ex.add_argument("--runs", type=Path, default=Path("runs/train"),
                    help="training runs <variant>-s<seed>/best.pt (default runs/train; the shipped checkpoints when empty)")
    ex.add_argument("--out", type=cli_args.output_dir, default=Path("runs/experiment"), help="results directory (resumed when present)")
    ex.add_argument("--doc", type=Path, default=Path("docs/results.md"), help="page whose generated part is replaced")
    ex.add_argument("--no-doc", action="store_true", help="write OUT/results.md instead of the page")
    ex.add_argument("--per-dataset", type=cli_args.at_least(1), default=20, help="test scenarios per dataset (ind, trafficjams, ngsim-i80)")
    ex.add_argument("--workers", type=cli_args.at_least(1), default=2)
    ex.add_argument("--figure-scenes", type=cli_args.at_least(1), default=300, help="logged scenes of the open-loop candidate figure")
    ex.add_argument("--replan-period", type=cli_args.replan_period, default=0.1, help="seconds between plans (multiple of 0.1)")
    ex.add_argument("--ablation-runs", nargs="*", default=None,
                    help="folders of seed-0 runs trained otherwise, each an ablation (default runs/train-long, "
                         "runs/train-dropout and runs/train-follow: make train-long, train-dropout, train-follow)")
    ex.add_argument("--ablation-per-dataset", type=cli_args.at_least(1), default=20, help="scenarios per dataset of the ablations")
    ex.set_defaults(func=_cmd_experiment)
