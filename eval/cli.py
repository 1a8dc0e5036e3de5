"""The ``conplan`` command line. Each command group lives in its own module with a ``register``
function; heavy imports happen inside the commands, so ``conplan --help`` is instant.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

COMMAND_MODULES = ("eval.cli_episode", "eval.cli_scenarios", "eval.cli_convert", "eval.cli_batch", "eval.cli_train",
                   "eval.cli_experiment")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="conplan", description=(
        "Closed-loop co-simulation: a constraint-aware planner drives the ego in SUMO while traffic is "
        "replayed from logs or driven by SUMO."))
    parser.add_argument("--cache", type=Path, default=None,
                        help="scenario cache directory (default: $CONPLAN_CACHE or ~/.cache/conplan)")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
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
