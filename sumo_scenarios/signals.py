"""The traffic lights of a recording: what each light showed and when, beside the log.

A signal log (``signals.parquet`` in a recording directory) has one row per switch of a light:
``t`` (s, the log's clock), ``tls_id`` (the light's id in the net) and ``state`` (SUMO's state string:
one character per controlled link, ``r`` red, ``y`` amber, ``g``/``G`` green, ``s`` green after a
stop, ``u`` red-amber, ``o``/``O`` off). A state holds from its row until the light's next row, and a
light's first row is its state from the start. Recordings authored with SUMO write one
(``SaveTLSSwitchStates``, sumo_scenarios.record); a recording without one leaves the lights to the
net's own programs.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_scenarios.errors import DataError, require_file
from sumo_scenarios.log import read_checked_parquet

SIGNALS_FILE = "signals.parquet"
LINK_STATES = frozenset("rRyYgGsuoO")
"""The characters of SUMO's traffic-light states (capital R and Y are read as r and y)."""


def validate_signals(df: pd.DataFrame, source: str | Path = "<signals>") -> pd.DataFrame:
    """``df`` with canonical types, sorted by (tls_id, t), or a DataError naming the column and row:
    the three columns, finite times, known state characters, one state length per light and one row
    per light and time."""
    for col in ("t", "tls_id", "state"):
        if col not in df.columns:
            raise DataError(source, col, "a signal-log column (t, tls_id, state)", f"columns {list(df.columns)}")
    out = pd.DataFrame({"t": pd.to_numeric(df["t"], errors="coerce"), "tls_id": df["tls_id"].astype(str),
                        "state": df["state"].astype(str)})
    bad = ~np.isfinite(out["t"].to_numpy(dtype=float))
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise DataError(source, "t", "a finite time in seconds", f"{df['t'].iloc[row]!r} in row {row}")
    for row, state in enumerate(out["state"]):
        if not state or set(state) - LINK_STATES:
            raise DataError(source, "state", f"SUMO link states ({''.join(sorted(LINK_STATES))})", f"{state!r} in row {row}")
    lengths = out.groupby("tls_id")["state"].agg(lambda s: s.str.len().nunique())
    if (lengths > 1).any():
        raise DataError(source, "state", "one state length per light", f"light {lengths[lengths > 1].index[0]!r}")
    dup = out.duplicated(["tls_id", "t"])
    if dup.any():
        row = int(np.flatnonzero(dup.to_numpy())[0])
        raise DataError(source, "t", "one row per light and time", f"light {out['tls_id'].iloc[row]!r} twice at t={out['t'].iloc[row]}")
    out["state"] = out["state"].str.replace("R", "r").str.replace("Y", "y")
    return out.sort_values(["tls_id", "t"], kind="stable").reset_index(drop=True)


def read_signals(path: str | Path) -> pd.DataFrame:
    """Read and check a signal log; a DataError names the file and the column at fault."""
    return read_checked_parquet(path, "signal log (Parquet)", validate_signals)


def tls_switches_to_signals(xml_file: str | Path, time_shift_s: float = 0.0) -> pd.DataFrame:
    """SUMO's ``SaveTLSSwitchStates`` output (``<tlsState time id state .../>`` at every switch) as a
    signal log, its times shifted by ``time_shift_s``; the last row of a light at one time wins."""
    xml_file = require_file(xml_file, "SUMO traffic-light state output")
    rows = []
    try:
        for _, el in ET.iterparse(xml_file, events=("end",)):
            if el.tag == "tlsState":
                rows.append((round(float(el.get("time")) + time_shift_s, 6), el.get("id"), el.get("state")))
            el.clear()
    except ET.ParseError as exc:
        raise DataError(xml_file, None, "well-formed XML", str(exc)) from exc
    df = pd.DataFrame(rows, columns=["t", "tls_id", "state"]).drop_duplicates(["tls_id", "t"], keep="last")
    return validate_signals(df, xml_file)


class SignalTimeline:
    """A signal log for look-ups: each light's state and the time to its next switch at any time."""

    def __init__(self, signals: pd.DataFrame):
        clean = validate_signals(signals)
        self._times = {tls: g["t"].to_numpy(float) for tls, g in clean.groupby("tls_id")}
        self._states = {tls: tuple(g["state"]) for tls, g in clean.groupby("tls_id")}

    @property
    def lights(self) -> tuple[str, ...]:
        return tuple(self._times)

    def state(self, tls_id: str, t_s: float) -> str | None:
        """The light's state at ``t_s`` (its first state before its first row; None: not in the log)."""
        if tls_id not in self._times:
            return None
        i = int(np.searchsorted(self._times[tls_id], t_s + 1e-9, side="right")) - 1
        return self._states[tls_id][max(i, 0)]

    def time_to_switch_s(self, tls_id: str, t_s: float) -> float:
        """Seconds from ``t_s`` to the light's next switch in the log (inf after its last one)."""
        times = self._times.get(tls_id)
        if times is None:
            return float("inf")
        i = int(np.searchsorted(times, t_s + 1e-9, side="right"))
        return float(times[i] - t_s) if i < len(times) else float("inf")
