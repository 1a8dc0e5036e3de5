"""`conplan run` (one episode) and `conplan demo` (the planners evaluated on the bundled scenarios)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from bridge.session import CAR_FOLLOW_MODEL, CAR_FOLLOW_MODELS
from eval import cli_args

DEMO_PLANNERS = ("expert", "constant-velocity", "idm", "pdm")
DEMO_SELECTION = "ind:test:10,trafficjams:test:10"
TRAFFIC_MODES = ("replay", "reactive", "hybrid")


def _run_planner(args: argparse.Namespace):
    """The PlannerSpec of ``--planner`` (as in eval; ``learned:VARIANT`` is a shipped checkpoint,
    ``learned`` the one of ``--checkpoint``), checked before the episode starts."""
    from eval.batch import check_planner, parse_planner
    from sumo_scenarios.errors import DataError

    text, checkpoints = args.planner, {}
    if text.startswith("learned"):
        from planner.checkpoint import shipped_checkpoints

        checkpoints = {name: str(path) for name, path in shipped_checkpoints().items()}
        if text == "learned" and args.checkpoint is None:
            raise DataError("--checkpoint", None, "--checkpoint PATH with --planner learned, or --planner "
                            f"learned:VARIANT for a shipped checkpoint ({', '.join(checkpoints) or 'none shipped'})")
        if args.checkpoint is not None:
            if text != "learned":
                raise DataError("--checkpoint", None, "either --planner learned --checkpoint PATH or "
                                "--planner learned:VARIANT (a shipped checkpoint)", f"both, {text!r}")
            text, checkpoints = "learned:checkpoint", {"checkpoint": str(args.checkpoint)}
    elif args.checkpoint is not None:
        raise DataError("--checkpoint", None, "--planner learned with it", f"--planner {text!r}")
    spec = parse_planner(text, checkpoints)
    check_planner(spec)
    return spec


def _cmd_run(args: argparse.Namespace) -> int:
    from bridge.episode import EpisodeConfig, run_episode
    from eval.table import format_episode
    from sumo_scenarios.catalog import resolve_scenario

    spec = _run_planner(args)
    recording, scenario = resolve_scenario(args.scenario, cache=args.cache)
    planner = spec.make()
    config = EpisodeConfig(traffic=args.traffic, seed=args.seed, fcd_file=args.fcd,
                           replan_period_s=args.replan_period, car_follow_model=args.car_follow_model,
                           lateral_resolution_m=args.lateral_resolution)
    result = run_episode(recording, scenario, planner, config)
    print(format_episode(result.row()))
    if args.fcd:
        from bridge.session import replay_command, write_replay_config

        name = args.fcd.name[: -len(".fcd.xml")] if args.fcd.name.endswith(".fcd.xml") else args.fcd.stem
        config_path = write_replay_config(args.fcd.with_name(f"{name}.sumocfg"), recording.net_path, args.fcd,
                                          config.dt_s)
        print(f"\nFCD written to {args.fcd} (the ego is vType conplan_ego), and {config_path} to replay it. "
              f"Watch it in sumo-gui:\n  {replay_command(config_path, args.fcd)}")
    if args.json:
        Path(args.json).write_text(json.dumps(result.row(), indent=1, default=float))
        print(f"metrics written to {args.json}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from eval.batch import parse_checkpoints
    from eval.report import run_demo
    from planner.checkpoint import shipped_checkpoints
    from sumo_scenarios.families import build_families

    families = sorted({item.split(":")[0] for item in args.scenarios.split(",")})
    build_families(families, cache=args.cache)
    checkpoints = {} if args.no_shipped else {name: str(path) for name, path in shipped_checkpoints().items()}
    given = parse_checkpoints(args.checkpoint)
    learned = list(args.learned) + [name for name in checkpoints if name not in args.learned]
    planners = list(DEMO_PLANNERS) + [f"learned:{name}" for name in learned]
    run_demo(args.scenarios, planners, args.out, cache=args.cache, workers=args.workers,
             checkpoints=checkpoints | given)
    return 0


def register(sub) -> None:
    run = sub.add_parser("run", help="run one closed-loop episode and print its metrics")
    run.add_argument("--scenario", required=True, help="scenario id (see `conplan scenarios list`) or recording path[#id]")
    run.add_argument("--planner", default="pdm", help="expert, constant-velocity, idm, pdm, learned (with "
                     "--checkpoint), learned:VARIANT (a shipped checkpoint), MODULE:CLASS (your own) or an "
                     "entry point of conplan.planners; options as in eval, pdm(horizon_s=4)")
    run.add_argument("--checkpoint", type=cli_args.existing_file, default=None, help="checkpoint of the learned planner")
    run.add_argument("--traffic", choices=TRAFFIC_MODES, default="replay")
    run.add_argument("--car-follow-model", choices=CAR_FOLLOW_MODELS, default=CAR_FOLLOW_MODEL,
                     help=f"SUMO's model of the released drivers (default {CAR_FOLLOW_MODEL})")
    run.add_argument("--lateral-resolution", type=cli_args.positive, default=None,
                     help="metres: SUMO's sublane model, so that its drivers see lateral positions in a lane")
    run.add_argument("--seed", type=cli_args.seed, default=0)
    run.add_argument("--replan-period", type=cli_args.replan_period, default=0.1,
                     help="seconds between plans (multiple of 0.1)")
    run.add_argument("--fcd", type=cli_args.output_file(".xml"), default=None,
                     help="write SUMO's FCD output, FILE.xml (replays in sumo-gui)")
    run.add_argument("--json", type=cli_args.output_file(".json"), default=None,
                     help="also write the metrics as JSON, FILE.json")
    run.set_defaults(func=_cmd_run)

    demo = sub.add_parser("demo", help="build the bundled scenarios, evaluate the planners on them, print the table, write the report")
    demo.add_argument("--scenarios", default=DEMO_SELECTION, help=f"selection (default {DEMO_SELECTION})")
    demo.add_argument("--out", type=cli_args.output_dir, default=Path("runs/demo"), help="results and report directory")
    demo.add_argument("--workers", type=cli_args.at_least(1), default=2)
    demo.add_argument("--learned", nargs="*", default=[], help="names of learned planners given by --checkpoint")
    demo.add_argument("--checkpoint", action="append", default=[], help="NAME=PATH of a learned planner")
    demo.add_argument("--no-shipped", action="store_true",
                      help="leave out the shipped checkpoints (learned:<variant>, seed 0, planner/checkpoints/)")
    demo.set_defaults(func=_cmd_demo)
