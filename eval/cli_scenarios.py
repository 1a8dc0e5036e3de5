"""`conplan scenarios ...`: list, build (and, with the scenario library, check and author)."""

from __future__ import annotations

import argparse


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


def register(sub) -> None:
    scenarios = sub.add_parser("scenarios", help="list, build, check or author scenarios")
    ssub = scenarios.add_subparsers(dest="scenarios_command", required=True)
    lst = ssub.add_parser("list", help="families, recordings and scenario counts per split")
    lst.set_defaults(func=_cmd_scenarios_list)
    build = ssub.add_parser("build", help="build the bundled scenario families into the cache")
    build.add_argument("--families", default=None, help="comma-separated (default: all)")
    build.add_argument("--force", action="store_true", help="rebuild families that are already built")
    build.set_defaults(func=_cmd_scenarios_build)
