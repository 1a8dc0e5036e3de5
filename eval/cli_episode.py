"""`conplan run` (one episode) and `conplan demo` (the planners compared on the bundled scenarios)."""

from __future__ import annotations

import argparse
import json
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


def register(sub) -> None:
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

    demo = sub.add_parser("demo", help="build the bundled scenarios and compare the planners on them")
    demo.add_argument("--scenarios", default="tiny", help="selection, e.g. tiny or ind:test:20")
    demo.add_argument("--seed", type=int, default=0)
    demo.set_defaults(func=_cmd_demo)
