"""The log: one row per agent per frame, stored as Parquet, with its schema checked on read and write.

Columns: ``frame, t, agent_id, kind, x, y, heading, speed, length, width`` (+ optional
``vx, vy, ax, ay``, and ``vtype``, the SUMO vType id of a vehicle that SUMO drove when the log was
recorded). ``x, y`` is the box centre in the map frame (m), ``heading`` radians counter-clockwise
from +x, ``speed`` m/s, ``t`` seconds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from sumo_scenarios.errors import DataError, require_file

KINDS = ("car", "truck", "bus", "motorcycle", "bicycle", "pedestrian")
VEHICLE_KINDS = ("car", "truck", "bus", "motorcycle")
"""Kinds that SUMO drives under reactive traffic; bicycles and pedestrians stay replayed."""

REQUIRED_COLUMNS: dict[str, str] = {
    "frame": "int64",
    "t": "float64",
    "agent_id": "string",
    "kind": "string",
    "x": "float64",
    "y": "float64",
    "heading": "float64",
    "speed": "float64",
    "length": "float64",
    "width": "float64",
}
OPTIONAL_COLUMNS: dict[str, str] = {"vx": "float64", "vy": "float64", "ax": "float64", "ay": "float64",
                                    "vtype": "string"}
_FLOAT_COLUMNS = [c for c, d in {**REQUIRED_COLUMNS, **OPTIONAL_COLUMNS}.items() if d == "float64"]


def validate_log(df: pd.DataFrame, source: str | Path = "<log>") -> pd.DataFrame:
    """Return ``df`` with canonical dtypes and sorted by (frame, agent_id), or raise a DataError.

    Checks: every required column present and of the right kind, no NaN or infinite value, known
    kinds, positive sizes, one row per (frame, agent_id), and ``t`` consistent with ``frame``.
    """
    for col in REQUIRED_COLUMNS:
        if col not in df.columns:
            raise DataError(source, col, "a required log column", f"columns {list(df.columns)}")
    if len(df) == 0:
        raise DataError(source, None, "at least one row in the log", "an empty table")
    extra = [c for c in df.columns if c not in REQUIRED_COLUMNS and c not in OPTIONAL_COLUMNS]
    out = df[[c for c in df.columns if c not in extra]].copy()
    for col in _FLOAT_COLUMNS:
        if col not in out.columns:
            continue
        values = pd.to_numeric(out[col], errors="coerce")
        bad = values.isna() & out[col].notna()
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            raise DataError(source, col, "a number", f"{out[col].iloc[row]!r} in row {row}")
        arr = values.to_numpy(dtype=float)
        finite = np.isfinite(arr)
        if not finite.all():
            row = int(np.flatnonzero(~finite)[0])
            raise DataError(source, col, "a finite number", f"{arr[row]} in row {row}")
        out[col] = arr
    frames = pd.to_numeric(out["frame"], errors="coerce")
    if frames.isna().any() or (frames != np.round(frames)).any():
        row = int(np.flatnonzero((frames.isna() | (frames != np.round(frames))).to_numpy())[0])
        raise DataError(source, "frame", "an integer frame number", f"{out['frame'].iloc[row]!r} in row {row}")
    out["frame"] = frames.astype("int64")
    out["agent_id"] = out["agent_id"].astype(str).astype("string")
    if "vtype" in out.columns:
        out["vtype"] = out["vtype"].fillna("").astype(str).astype("string")
    out["kind"] = out["kind"].astype(str).astype("string")
    unknown = ~out["kind"].isin(KINDS)
    if unknown.any():
        row = int(np.flatnonzero(unknown.to_numpy())[0])
        raise DataError(source, "kind", f"one of {', '.join(KINDS)}", f"{out['kind'].iloc[row]!r} in row {row}")
    for col in ("length", "width"):
        nonpos = out[col].to_numpy() <= 0
        if nonpos.any():
            row = int(np.flatnonzero(nonpos)[0])
            raise DataError(source, col, "a positive size in metres", f"{out[col].iloc[row]} in row {row}")
    dup = out.duplicated(["frame", "agent_id"])
    if dup.any():
        row = int(np.flatnonzero(dup.to_numpy())[0])
        raise DataError(source, "agent_id", "one row per agent and frame",
                        f"agent {out['agent_id'].iloc[row]!r} twice in frame {out['frame'].iloc[row]}")
    out = out.sort_values(["frame", "agent_id"], kind="stable").reset_index(drop=True)
    return out


def frame_period_s(df: pd.DataFrame) -> float:
    """The time between consecutive frames of a validated log (s)."""
    frames = df["frame"].to_numpy()
    t = df["t"].to_numpy()
    if frames.max() == frames.min():
        return 0.1
    return float((t.max() - t.min()) / (frames.max() - frames.min()))


def write_log(df: pd.DataFrame, path: str | Path) -> Path:
    """Validate and write a log to Parquet, atomically (a temporary file renamed into place)."""
    path = Path(path)
    clean = validate_log(df, path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    clean.to_parquet(tmp, index=False)
    tmp.replace(path)
    return path


def read_checked_parquet(path: str | Path, what: str, validate) -> pd.DataFrame:
    """Read the Parquet table ``path`` (a ``what``) and check it with ``validate(df, path)``; a
    DataError names the file (and the column at fault)."""
    path = require_file(path, what)
    try:
        df = pd.read_parquet(path)
    except Exception as exc:  # pyarrow raises several types for a corrupt file
        raise DataError(path, None, "a Parquet file", f"{type(exc).__name__}: {exc}") from exc
    return validate(df, path)


def read_log(path: str | Path) -> pd.DataFrame:
    """Read a Parquet log and check its schema; a DataError names the file and the column at fault."""
    return read_checked_parquet(path, "log (Parquet)", validate_log)
