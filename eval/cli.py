"""The ``conplan`` command line. Each command group lives in its own module with a ``register``
function; heavy imports happen inside the commands, so ``conplan --help`` is instant.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import threading
from pathlib import Path

from eval.cli_args import EXIT_USAGE

COMMAND_MODULES = ("eval.cli_episode", "eval.cli_scenarios", "eval.cli_convert", "eval.cli_batch", "eval.cli_train",
                   "eval.cli_experiment")


class Parser(argparse.ArgumentParser):
    """argparse with its mistakes reported as one ``conplan: error:`` line (exit 2), like bad input."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"conplan: error: {self.prog}: {message} (see {self.prog} --help)\n")


def _interrupt(signum, frame):
    """SIGTERM as SIGINT: the running command stops at once, keeping what it finished."""
    raise KeyboardInterrupt(signum)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="conplan", description=(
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

    in_main_thread = threading.current_thread() is threading.main_thread()  # only it may set handlers
    previous = signal.signal(signal.SIGTERM, _interrupt) if in_main_thread else None
    try:
        code = args.func(args)
        sys.stdout.flush()  # here, so that a reader that went away is a BrokenPipeError caught below
        return code
    except DataError as exc:
        print(f"conplan: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt as exc:
        signum = exc.args[0] if exc.args and isinstance(exc.args[0], int) else signal.SIGINT
        print(f"conplan: interrupted by {signal.Signals(signum).name}; finished work is kept", file=sys.stderr)
        return 128 + signum
    except BrokenPipeError:  # the reader went away (`conplan table DIR | head`): nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    finally:
        if in_main_thread:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
