"""Reading the tables that users bring (CSV files, SQLite tables), with one set of checks for every
converter: the file exists and is not empty, every needed column is there, and every value parses
as what its column holds (a finite number, an integer, or text). A DataError names the file, the
column, the line (or row) and what was expected.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_scenarios.errors import DataError, require_file

TAIL_BYTES = 1 << 16
"""How much of a file's end is read to check its last line (longer than any line of a dataset)."""
KINDS = ("float", "int", "str")
"""What a column holds: a finite number, an integer (also written as 12.0), or any text."""


@dataclass(frozen=True)
class Range:
    """The values a column may physically hold: from ``lo`` to ``hi`` (``lo`` excluded when
    ``lo_open``), in ``unit``."""

    lo: float
    hi: float
    unit: str = ""
    lo_open: bool = False

    def outside(self, values: np.ndarray) -> np.ndarray:
        low = values <= self.lo if self.lo_open else values < self.lo
        return low | (values > self.hi)

    def describe(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        if self.lo_open and self.lo == 0:
            low = "a positive value"
        else:
            low = f"a value {'above' if self.lo_open else 'of at least'} {self.lo:g}{unit}"
        high = (" of" if self.lo_open and self.lo == 0 else " and") + f" at most {self.hi:g}{unit}"
        return low + (high if np.isfinite(self.hi) else "")


MAX_POSITION_M = 1e6
"""A position further than 1000 km from its frame's origin is not in any local frame of a road."""
MAX_SIZE_M = 30.0
"""Longer than any road vehicle (a truck with a trailer is about 25 m)."""
MAX_SPEED_MPS = 100.0
"""360 km/h: faster than any road vehicle in a traffic dataset."""
MAX_ACCEL_MPS2 = 50.0
"""Five g: far beyond any vehicle's acceleration or braking, loose enough for the datasets' noise."""
FRAME_RATE_HZ = Range(1.0, 1000.0, "Hz")
"""Camera and drone recordings run at 10 to 30 Hz; outside this a frame number is not a time."""
MAX_RECORDING_S = 86_400.0
"""A recording spans at most a day; a longer span is a wrong time column, not traffic."""
MAX_LOG_ROWS = 10_000_000
"""The most log rows a conversion may create (about 1 GB in memory), checked before allocating them."""


def check_ranges(table: pd.DataFrame, ranges: Mapping[str, Range], source: str | Path,
                 where: Callable[[int], str]) -> None:
    """Every value of each column of ``ranges`` inside its Range; else a DataError naming the file,
    the column and the first row outside (``where(i)`` names row ``i``)."""
    for col, allowed in ranges.items():
        values = table[col].to_numpy(dtype=float)
        bad = allowed.outside(values)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise DataError(source, col, allowed.describe(), f"{values[i]:g} on {where(i)}")


def check_span(times_s: np.ndarray, source: str | Path, column: str, where: Callable[[int], str]) -> None:
    """Times (s) at least 0 and within ``MAX_RECORDING_S`` of the earliest; else a DataError naming
    the first row outside."""
    times_s = np.asarray(times_s, dtype=float)
    check_ranges(pd.DataFrame({column: times_s}), {column: Range(0.0, np.inf, "s")}, source, where)
    late = times_s - times_s.min() > MAX_RECORDING_S
    if late.any():
        i = int(np.flatnonzero(late)[0])
        raise DataError(source, column, f"a recording of at most {MAX_RECORDING_S:g} s (a day)",
                        f"{times_s[i] - times_s.min():g} s after the first time on {where(i)}")


def read_csv(path: str | Path, columns: Mapping[str, str], *, what: str) -> pd.DataFrame:
    """The ``columns`` ({name: kind}) of a CSV file with a header row, parsed and checked.

    Other columns of the file are not read. Lines are counted as in an editor: the header is line 1.
    """
    path = require_file(path, what)
    try:
        header = pd.read_csv(path, nrows=0, skipinitialspace=True)
    except pd.errors.EmptyDataError as exc:
        raise DataError(path, None, f"a {what} with a header row", "an empty file") from exc
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise DataError(path, None, f"a {what} in CSV format", f"{type(exc).__name__}: {exc}") from exc
    names = [str(c).strip() for c in header.columns]
    for col in columns:
        if col not in names:
            raise DataError(path, col, f"a column of the {what}", f"columns {names}")
    wanted = [c for c in header.columns if str(c).strip() in columns]
    text_columns = {c: str for c in wanted if columns[str(c).strip()] == "str"}
    try:
        # Number columns parse in pandas' C reader (fast); keep_default_na=False keeps an empty text
        # cell as "" and turns a number column holding "", "NaN" or words into text, checked below.
        raw = pd.read_csv(path, usecols=wanted, dtype=text_columns, keep_default_na=False, skipinitialspace=True)
    except (pd.errors.ParserError, UnicodeDecodeError, ValueError) as exc:
        raise DataError(path, None, f"a {what} in CSV format", f"{type(exc).__name__}: {exc}") from exc
    raw.columns = [str(c).strip() for c in raw.columns]
    if len(raw) == 0:
        raise DataError(path, None, f"at least one data row in the {what}", "only a header")
    _check_last_line(path, len(header.columns), len(raw) + 1)

    def text_of(col: str) -> pd.Series:
        original = next(c for c in wanted if str(c).strip() == col)
        return pd.read_csv(path, usecols=[original], dtype=str, keep_default_na=False)[original]

    return parse_columns(raw, columns, path, line_of, text_of)


def line_of(i: int) -> str:
    """Where data row ``i`` of a CSV file is, as an editor counts (the header is line 1)."""
    return f"line {i + 2}"


def _check_last_line(path: Path, fields: int, line: int) -> None:
    """Refuse a file cut short: its last line must end with a line break and hold every field of the
    header (a cut line would otherwise pass with its last value cut, 9.144 read as 9.1)."""
    with open(path, "rb") as f:
        f.seek(0, os.SEEK_END)
        f.seek(max(0, f.tell() - TAIL_BYTES))
        tail = f.read()
    last = tail.rstrip(b"\r\n").rsplit(b"\n", 1)[-1].decode("utf-8", errors="replace")
    if not tail.endswith(b"\n"):
        raise DataError(path, None, "whole lines, the last one ending with a line break (is the file cut short?)",
                        f"line {line} without one: {last[-40:]!r}")
    found = len(next(csv.reader([last])))
    if found != fields:
        raise DataError(path, None, f"{fields} fields on every line, as in the header (is the file cut short?)",
                        f"{found} on line {line}")


def parse_columns(raw: pd.DataFrame, columns: Mapping[str, str], source: str | Path,
                  where: Callable[[int], str],
                  text_of: Callable[[str], pd.Series] | None = None) -> pd.DataFrame:
    """``raw``'s ``columns`` ({name: kind}) converted to float, int64 or stripped text.

    ``where(i)`` names row ``i`` in messages ("line 7", "row 5 of table Trajectory"); ``text_of(col)``,
    if given, returns a column's cells as written, to quote them. Empty cells, text in a number column,
    NaN and infinities are all rejected in number columns.
    """
    out = {}
    for col, kind in columns.items():
        if kind not in KINDS:
            raise ValueError(f"column kind {kind!r} is not one of {KINDS}")
        values = raw[col]
        if kind == "str":
            out[col] = values.astype(str).str.strip()
            continue
        if pd.api.types.is_numeric_dtype(values):
            numbers = values.to_numpy(dtype=float)
        else:
            numbers = pd.to_numeric(values.astype(str).str.strip(), errors="coerce").to_numpy(dtype=float)
        bad = ~np.isfinite(numbers)
        if kind == "int":
            bad |= np.isfinite(numbers) & (numbers != np.round(numbers))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            expected = "an integer" if kind == "int" else "a finite number"
            cell = text_of(col).iloc[i] if text_of is not None else values.iloc[i]
            raise DataError(source, col, expected, f"{cell!r} on {where(i)}")
        out[col] = numbers.astype(np.int64) if kind == "int" else numbers
    return pd.DataFrame(out, index=raw.index)


def first_duplicate(df: pd.DataFrame, keys: list[str]) -> int | None:
    """Position of the first row whose ``keys`` repeat an earlier row's, or None."""
    dup = df.duplicated(keys).to_numpy()
    return int(np.flatnonzero(dup)[0]) if dup.any() else None
