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
    from sumo_scenarios.author import author_recording

    result = author_recording(args.net, args.out, duration_s=args.duration, route_files=args.routes or (),
                              random_demand=args.random_trips, seed=args.seed, split=args.split, force=args.force)
    print(result.report.format())
    print(f"written to {result.recording.root}; run one with: conplan run --scenario {result.recording.root}")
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
    author = ssub.add_parser("author", help="simulate demand on your own SUMO net and make a recording")
    author.add_argument("--net", type=Path, required=True)
    demand = author.add_mutually_exclusive_group(required=True)
    demand.add_argument("--routes", type=Path, nargs="+", help="SUMO route files")
    demand.add_argument("--random-trips", action="store_true", help="random trips (SUMO's randomTrips.py)")
    author.add_argument("--duration", type=cli_args.positive, required=True, help="seconds to simulate")
    author.add_argument("--seed", type=cli_args.seed, default=0)
    author.add_argument("--split", choices=("train", "val", "test"), default=None)
    author.add_argument("--out", type=cli_args.output_dir, required=True, help="the recording directory to write")
    author.add_argument("--force", action="store_true",
                        help="replace a recording conplan wrote there (never other files)")
    author.set_defaults(func=_cmd_scenarios_author)
