"""`conplan scenarios ...`: list, build, check and author scenarios."""

from __future__ import annotations

import argparse
from pathlib import Path

from eval import cli_args


def _cmd_scenarios_list(args: argparse.Namespace) -> int:
    from eval.table import format_rows
    from sumo_scenarios.catalog import cache_dir, summary
    from sumo_scenarios.recording import SPLITS

    rows = summary(cache=args.cache)
    if not rows:
        print(f"no scenarios in {args.cache or cache_dir()}; build the bundled ones with: conplan scenarios build")
        return 0
    print(format_rows(rows))
    totals: dict[str, dict[str, int]] = {}
    for row in rows:
        splits = totals.setdefault(row["family"], {split: 0 for split in SPLITS})
        splits[row["split"]] += row["scenarios"]
    print("\nscenarios per family and split:")
    for family, splits in totals.items():
        print(f"{family} " + ", ".join(f"{split} {n}" for split, n in splits.items()))
    return 0


def _cmd_scenarios_build(args: argparse.Namespace) -> int:
    from sumo_scenarios.families import build_families

    names = args.families.split(",") if args.families else None
    recordings = build_families(names, cache=args.cache, force=args.force)
    print(f"{len(recordings)} recordings, {sum(len(r.scenarios) for r in recordings)} scenarios")
    return 0


def _cmd_scenarios_check(args: argparse.Namespace) -> int:
    from sumo_scenarios.check import check_recording

    report = check_recording(args.path)
    print(report.format())
    return 0 if report.ok else 1


def _cmd_scenarios_author(args: argparse.Namespace) -> int:
    import shlex

    from sumo_scenarios.author import author_recording
    from sumo_scenarios.errors import DataError
    from sumo_scenarios.sumo_config import read_sumo_config

    config = read_sumo_config(args.config) if args.config else None
    if config is None and args.net is None:
        raise DataError("--net", None, "--net NET.net.xml or --config SIM.sumocfg")
    if config is not None and args.net is not None:
        raise DataError("--net", None, "either --net or --config (whose net-file it is)", "both")
    net = args.net if config is None else config.net_file
    routes = args.routes or (() if args.random_trips or config is None else config.route_files)
    additional = args.additional or (() if config is None else config.additional_files)
    begin = args.begin if args.begin is not None else (config.begin_s if config else 0.0)
    duration = args.duration
    if duration is None and config is not None and config.end_s is not None:
        duration = config.end_s - begin - args.warmup
    if duration is None:
        raise DataError("--duration", None, "seconds to simulate (or a .sumocfg with an end time)", "none")
    if not routes and not args.random_trips:
        raise DataError(args.config or "--routes", "route-files", "route files (--routes, or in the .sumocfg) "
                        "or --random-trips", "none")
    result = author_recording(net, args.out, duration_s=duration, route_files=routes, additional_files=additional,
                              random_demand=args.random_trips, random_trips_options=shlex.split(args.random_trips_options),
                              begin_s=begin, warmup_s=args.warmup, seed=args.seed, family=args.family,
                              split=args.split, force=args.force)
    print(result.report.format())
    rec = result.recording
    print(f"written to {rec.root} (family {rec.meta.family}); run one with: conplan run --scenario {rec.root}, "
          f"or a batch: conplan eval --scenarios {rec.meta.family}:3 ...")
    return 0


def register(sub) -> None:
    scenarios = sub.add_parser("scenarios", help="list, build, check or author scenarios")
    ssub = scenarios.add_subparsers(dest="scenarios_command", required=True)
    lst = ssub.add_parser("list", help="families, recordings and scenario counts per split")
    lst.set_defaults(func=_cmd_scenarios_list)
    build = ssub.add_parser("build", help="build the bundled scenario families into the cache")
    build.add_argument("--families", default=None, help="comma-separated (default: all)")
    build.add_argument("--force", action="store_true", help="rebuild families that are already built")
    build.set_defaults(func=_cmd_scenarios_build)
    check = ssub.add_parser("check", help="validate a recording; exits non-zero on errors")
    check.add_argument("path", type=Path)
    check.set_defaults(func=_cmd_scenarios_check)
    author = ssub.add_parser("author", help="simulate demand on your own SUMO net (or .sumocfg) and make a recording")
    author.add_argument("--config", type=cli_args.existing_file, default=None,
                        help="your SUMO configuration (.sumocfg): net, routes, additional files, begin, end")
    author.add_argument("--net", type=cli_args.existing_file, default=None, help="your net (without --config)")
    demand = author.add_mutually_exclusive_group()
    demand.add_argument("--routes", type=cli_args.existing_file, nargs="+", help="SUMO route files")
    demand.add_argument("--random-trips", action="store_true", help="random trips (SUMO's randomTrips.py)")
    author.add_argument("--random-trips-options", default="",
                        help="options passed on to randomTrips.py, e.g. '--fringe-factor 10 --period 0.5'")
    author.add_argument("--additional", type=cli_args.existing_file, nargs="+",
                        help="SUMO additional files (traffic-light programs, vTypes, ...)")
    author.add_argument("--duration", type=cli_args.positive, default=None,
                        help="seconds recorded (default: the .sumocfg's end - begin - warm-up)")
    author.add_argument("--begin", type=cli_args.non_negative, default=None,
                        help="simulation start, s (default: the .sumocfg's, else 0)")
    author.add_argument("--warmup", type=cli_args.non_negative, default=0.0,
                        help="seconds simulated before the recording starts, so that the net is full")
    author.add_argument("--family", default=None, help="the family (default: the name of --out's folder)")
    author.add_argument("--seed", type=cli_args.seed, default=0)
    author.add_argument("--split", choices=("train", "val", "test"), default=None)
    author.add_argument("--out", type=cli_args.output_dir, required=True, help="the recording directory to write")
    author.add_argument("--force", action="store_true",
                        help="replace a recording conplan wrote there (never other files)")
    author.set_defaults(func=_cmd_scenarios_author)
