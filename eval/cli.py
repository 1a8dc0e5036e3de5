"""The ``conplan`` command line. Heavy imports happen inside the commands, so ``--help`` is instant."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

DEMO_PLANNERS = ("expert", "constant-velocity", "idm", "pdm")
TRAFFIC_MODES = ("replay", "reactive")


def _cmd_run(args: argparse.Namespace) -> int:
    from bridge.episode import EpisodeConfig, run_episode
    from eval.table import format_episode
    from planner.registry import make_planner
    from sumo_scenarios.catalog import resolve_scenario

    recording, scenario = resolve_scenario(args.scenario, cache=args.cache)
    options = {"checkpoint": args.checkpoint} if args.checkpoint else {}
    planner = make_planner(args.planner, **options)
    config = EpisodeConfig(traffic=args.traffic, seed=args.seed, fcd_file=args.fcd,
                           replan_period_s=args.replan_period)
    result = run_episode(recording, scenario, planner, config)
    print(format_episode(result.row()))
    if args.fcd:
        print(f"\nFCD written to {args.fcd}. Watch it in sumo-gui with SUMO's replay tool:\n"
              f"  python $SUMO_HOME/tools/fcdReplay.py -f {args.fcd} -k '' -n {recording.net_path}")
    if args.json:
        Path(args.json).write_text(json.dumps(result.row(), indent=1, default=float))
        print(f"metrics written to {args.json}")
    return 0


def _cmd_scenarios_list(args: argparse.Namespace) -> int:
    from eval.table import format_rows
    from sumo_scenarios.catalog import cache_dir, summary

    rows = summary(cache=args.cache)
    if not rows:
        print(f"no scenarios in {args.cache or cache_dir()}; build the bundled ones with: conplan scenarios build")
        return 0
    print(format_rows(rows))
    return 0


def _cmd_scenarios_build(args: argparse.Namespace) -> int:
    from sumo_scenarios.families import FAMILIES, build_families

    names = args.families.split(",") if args.families else None
    for name in names or []:
        if name not in FAMILIES:
            raise SystemExit(f"unknown family {name!r}; known: {', '.join(FAMILIES)}")
    recordings = build_families(names, cache=args.cache, force=args.force)
    print(f"{len(recordings)} recordings, {sum(len(r.scenarios) for r in recordings)} scenarios")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from bridge.episode import EpisodeConfig, run_episode
    from eval.table import format_rows
    from planner.registry import make_planner
    from sumo_scenarios.catalog import select_scenarios
    from sumo_scenarios.families import build_families

    build_families(["tiny"], cache=args.cache)
    pairs = select_scenarios(args.scenarios, cache=args.cache)
    rows = []
    for planner_name in DEMO_PLANNERS:
        for traffic in TRAFFIC_MODES:
            for recording, scenario in pairs:
                planner = make_planner(planner_name)
                result = run_episode(recording, scenario, planner, EpisodeConfig(traffic=traffic, seed=args.seed))
                rows.append(result.row())
    print(format_rows(_demo_summary(rows)))
    return 0


def _demo_summary(rows: list[dict]) -> list[dict]:
    """Per planner and traffic mode: the episode count and the mean of each headline metric."""
    import pandas as pd

    df = pd.DataFrame(rows)
    grouped = df.groupby(["planner", "traffic"], sort=False)
    out = grouped.agg(
        episodes=("scenario_id", "size"),
        progress=("progress", "mean"),
        success_pct=("success", lambda s: 100 * s.mean()),
        collision_pct=("collision", lambda s: 100 * s.mean()),
        at_fault_pct=("at_fault_collision", lambda s: 100 * s.mean()),
        offroad_pct=("offroad", lambda s: 100 * s.mean()),
        stuck_pct=("stuck", lambda s: 100 * s.mean()),
        risk_factor=("risk_factor", "mean"),
        plan_ms_p50=("planner_time_p50_ms", "median"),
    ).reset_index()
    return out.to_dict("records")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="conplan", description=(
        "Closed-loop co-simulation: a constraint-aware planner drives the ego in SUMO while traffic is "
        "replayed from logs or driven by SUMO."))
    parser.add_argument("--cache", type=Path, default=None,
                        help="scenario cache directory (default: $CONPLAN_CACHE or ~/.cache/conplan)")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run one closed-loop episode and print its metrics")
    run.add_argument("--scenario", required=True, help="scenario id (see `conplan scenarios list`) or recording path[#id]")
    run.add_argument("--planner", default="pdm", help="expert, constant-velocity, idm, pdm or learned")
    run.add_argument("--checkpoint", default=None, help="checkpoint of the learned planner")
    run.add_argument("--traffic", choices=TRAFFIC_MODES, default="replay")
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--replan-period", type=float, default=0.1, help="seconds between plans (multiple of 0.1)")
    run.add_argument("--fcd", type=Path, default=None, help="write SUMO's FCD output (replays in sumo-gui)")
    run.add_argument("--json", type=Path, default=None, help="also write the metrics as JSON")
    run.set_defaults(func=_cmd_run)

    scenarios = sub.add_parser("scenarios", help="list, build, check or author scenarios")
    ssub = scenarios.add_subparsers(dest="scenarios_command", required=True)
    lst = ssub.add_parser("list", help="families, recordings and scenario counts per split")
    lst.set_defaults(func=_cmd_scenarios_list)
    build = ssub.add_parser("build", help="build the bundled scenario families into the cache")
    build.add_argument("--families", default=None, help="comma-separated (default: all)")
    build.add_argument("--force", action="store_true", help="rebuild families that are already built")
    build.set_defaults(func=_cmd_scenarios_build)

    demo = sub.add_parser("demo", help="build the bundled scenarios and compare the planners on them")
    demo.add_argument("--scenarios", default="tiny", help="selection, e.g. tiny or ind:test:20")
    demo.add_argument("--seed", type=int, default=0)
    demo.set_defaults(func=_cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from sumo_scenarios.errors import DataError

    try:
        return args.func(args)
    except DataError as exc:
        print(f"conplan: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
