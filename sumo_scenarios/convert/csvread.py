"""Reading the tables that users bring (CSV files, SQLite tables), with one set of checks for every
converter: the file exists and is not empty, every needed column is there, and every value parses
as what its column holds (a finite number, an integer, or text). A DataError names the file, the
column, the line (or row) and what was expected.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_scenarios.errors import DataError, require_file

KINDS = ("float", "int", "str")
"""What a column holds: a finite number, an integer (also written as 12.0), or any text."""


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

    def text_of(col: str) -> pd.Series:
        original = next(c for c in wanted if str(c).strip() == col)
        return pd.read_csv(path, usecols=[original], dtype=str, keep_default_na=False)[original]

    return parse_columns(raw, columns, path, lambda i: f"line {i + 2}", text_of)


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
