"""Argument types of the ``conplan`` commands: every value is checked when the command line is read,
before any work starts, so that a mistake is one ``conplan: error:`` line (exit 2) and not a traceback
or a batch of error rows. Nothing heavy is imported here (``conplan --help`` stays instant).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
"""Exit codes (docs/cli.md): done; done but failed (every episode an error row, a check with errors);
bad input or a wrong argument. An interrupted command exits 128 + the signal's number."""
STEP_S = 0.1
"""The simulation step (bridge.session.STEP_S; a test keeps them equal): replanning periods are
multiples of it."""
MAX_SEED = 2**31 - 1
"""SUMO's --seed is a C int."""
MAX_REPLAN_PERIOD_S = 10.0
"""Longer than any planning horizon: the ego would drive blind past its plan's end."""


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def replan_period(text: str) -> float:
    """Seconds between plans: a multiple of the 0.1 s step, from 0.1 to 10 s."""
    value = _number(text)
    steps = value / STEP_S
    if not 1 - 1e-9 <= steps <= MAX_REPLAN_PERIOD_S / STEP_S + 1e-9 or abs(steps - round(steps)) > 1e-6:
        raise argparse.ArgumentTypeError(f"expected a multiple of {STEP_S} s from {STEP_S} to "
                                         f"{MAX_REPLAN_PERIOD_S:g} s, got {text!r}")
    return round(steps) * STEP_S


def seed(text: str) -> int:
    """A seed from 0 to 2^31 - 1 (what SUMO takes)."""
    value = _integer(text)
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"expected a seed from 0 to {MAX_SEED}, got {text!r}")
    return value


def at_least(lowest: int) -> Callable[[str], int]:
    """An integer type of at least ``lowest`` (worker counts, snapshot counts, steps)."""
    def parse(text: str) -> int:
        value = _integer(text)
        if value < lowest:
            raise argparse.ArgumentTypeError(f"expected an integer of at least {lowest}, got {text!r}")
        return value

    parse.__name__ = f"integer >= {lowest}"
    return parse


def positive(text: str) -> float:
    """A finite number above 0 (frames per second, durations)."""
    value = _number(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def non_negative(text: str) -> float:
    """A finite number of at least 0 (magnitudes where 0 turns a thing off)."""
    value = _number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return value


def fraction(text: str) -> float:
    """A share in [0, 1]."""
    value = _number(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}")
    return value


def time_limit(text: str) -> float:
    """Wall-clock seconds per episode, 0 for none."""
    value = _number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected seconds >= 0 (0: no limit), got {text!r}")
    return value


def output_file(*suffixes: str) -> Callable[[str], Path]:
    """A file to write: one of ``suffixes`` (case-insensitive), not a directory, in an existing folder."""
    def parse(text: str) -> Path:
        path = Path(text).expanduser()
        if not any(path.name.lower().endswith(s) for s in suffixes):
            raise argparse.ArgumentTypeError(f"expected a file name ending in {' or '.join(suffixes)}, got {text!r}")
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"expected a file to write, got the directory {text!r}")
        if not path.parent.is_dir():
            raise argparse.ArgumentTypeError(f"expected a file in an existing folder, but {str(path.parent)!r} "
                                             "is not one")
        return path

    parse.__name__ = "output file"
    return parse


def output_dir(text: str) -> Path:
    """A directory to write: not an existing file, under no existing file (its contents are checked
    by the command, which knows what it writes: sumo_scenarios.outdir)."""
    path = Path(text).expanduser()
    for p in (path, *path.parents):
        if p.exists():
            if not p.is_dir():
                raise argparse.ArgumentTypeError(f"expected a directory, but {str(p)!r} is a file")
            break
    return path


def existing_file(text: str) -> Path:
    """A file to read, that exists."""
    path = Path(text).expanduser()
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"expected an existing file, got {text!r} "
                                         f"({'a directory' if path.is_dir() else 'no such file'})")
    return path
