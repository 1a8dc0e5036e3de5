"""From a dataset's samples (one row per agent per source time) to a conplan log on the simulation's
time grid: missing sizes of pedestrians and bicycles filled in, positions, speeds and the optional
velocity and acceleration components interpolated linearly, headings on the circle, and never
across a gap in a track.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_scenarios.convert.csvread import MAX_LOG_ROWS
from sumo_scenarios.errors import DataError
from sumo_scenarios.geometry import wrap_angle

TYPICAL_SIZE_M: dict[str, tuple[float, float]] = {
    # (length, width). Datasets give vulnerable road users no box (inD writes 0 x 0). A walking person
    # sweeps about half a metre each way; a bicycle with its rider is about 1.8 m by 0.6 m.
    "pedestrian": (0.5, 0.5),
    "bicycle": (1.8, 0.6),
}
GAP_FACTOR = 1.5
"""Consecutive samples of a track more than this many source periods apart bound a gap."""
TIME_TOLERANCE_S = 1e-6
"""A sample time this close to a simulation step is on it (source times carry float error)."""
SAMPLE_COLUMNS = ("agent_id", "kind", "length", "width", "t", "x", "y", "heading", "speed")
OPTIONAL_COLUMNS = ("vx", "vy", "ax", "ay")


def fill_sizes(kind: pd.Series, length: pd.Series, width: pd.Series, source: str,
               where: Callable[[int], str]) -> tuple[np.ndarray, np.ndarray, int]:
    """Lengths and widths with non-positive sizes of pedestrians and bicycles replaced by
    ``TYPICAL_SIZE_M``, and how many rows were filled. A vehicle without a positive size is an error
    (``where(i)`` names row ``i``)."""
    kinds = kind.to_numpy(dtype=str)
    lengths, widths = length.to_numpy(dtype=float).copy(), width.to_numpy(dtype=float).copy()
    missing = (lengths <= 0) | (widths <= 0)
    filled = 0
    for k, (typ_l, typ_w) in TYPICAL_SIZE_M.items():
        rows = missing & (kinds == k)
        lengths[rows & (lengths <= 0)] = typ_l
        widths[rows & (widths <= 0)] = typ_w
        filled += int(rows.sum())
    still = (lengths <= 0) | (widths <= 0)
    if still.any():
        i = int(np.flatnonzero(still)[0])
        raise DataError(source, "length/width", f"a positive size for a {kinds[i]}",
                        f"{length.iloc[i]} x {width.iloc[i]} on {where(i)}")
    return lengths, widths, filled


def samples_to_log(samples: pd.DataFrame, source_period_s: float, step_s: float,
                   source: str | Path | None = None) -> pd.DataFrame:
    """The log of ``samples`` (columns ``SAMPLE_COLUMNS`` + any of ``OPTIONAL_COLUMNS``) at ``step_s``.

    ``t`` of the samples is in seconds; the log's frame 0 (t = 0) is the earliest sample. Each track
    is cut at its gaps and each piece gives the steps that fall within it; a step that coincides with
    a sample takes that sample's values exactly. ``kind``, ``length`` and ``width`` are per agent
    (the first sample's). The log may have at most ``MAX_LOG_ROWS`` rows, checked before they are
    made (a DataError naming ``source``, the file the samples come from).
    """
    if not source_period_s > 0 or not step_s > 0:
        raise DataError(None, "step_s", "positive source and simulation periods", f"{source_period_s}, {step_s}")
    spans = samples.groupby("agent_id")["t"].agg(["min", "max"])
    rows = float(((spans["max"] - spans["min"]) / step_s + 1).sum())
    if rows > MAX_LOG_ROWS:
        raise DataError(source, "t", f"tracks that make at most {MAX_LOG_ROWS:,} log rows at {step_s:g} s",
                        f"about {rows:,.0f} rows ({len(spans)} tracks)")
    optional = [c for c in OPTIONAL_COLUMNS if c in samples.columns]
    linear = ["x", "y", "speed", *optional]
    ordered = samples.sort_values(["agent_id", "t"], kind="stable")
    t0 = float(ordered["t"].min())
    pieces = []
    for agent_id, g in ordered.groupby("agent_id", sort=True):
        t = g["t"].to_numpy(dtype=float) - t0
        values = {c: g[c].to_numpy(dtype=float) for c in linear}
        heading = g["heading"].to_numpy(dtype=float)
        breaks = np.flatnonzero(np.diff(t) > GAP_FACTOR * source_period_s) + 1
        for idx in np.split(np.arange(len(t)), breaks):
            ts = t[idx]
            k0 = math.ceil(ts[0] / step_s - TIME_TOLERANCE_S / step_s)
            k1 = math.floor(ts[-1] / step_s + TIME_TOLERANCE_S / step_s)
            if k1 < k0:
                continue
            k = np.arange(k0, k1 + 1)
            tk = np.clip(k * step_s, ts[0], ts[-1])  # the tolerance must not extrapolate
            piece = {"frame": k, "agent_id": agent_id}
            for c in linear:
                piece[c] = np.interp(tk, ts, values[c][idx])
            piece["heading"] = wrap_angle(np.interp(tk, ts, np.unwrap(heading[idx])))
            pieces.append(pd.DataFrame(piece))
    if not pieces:
        raise DataError(None, "t", f"tracks spanning at least one {step_s} s step", "none")
    out = pd.concat(pieces, ignore_index=True)
    static = ordered.groupby("agent_id", sort=True)[["kind", "length", "width"]].first()
    out = out.join(static, on="agent_id")
    out["t"] = out["frame"] * step_s
    cols = ["frame", "t", "agent_id", "kind", "x", "y", "heading", "speed", "length", "width", *optional]
    return out[cols].sort_values(["frame", "agent_id"], kind="stable").reset_index(drop=True)


HEADING_CHORD_M = 1.0
"""Heading from motion is the direction of a chord at least this long through the point: positions
jitter by centimetres, so shorter moves (a stopped car) say nothing about where a vehicle points."""


def heading_from_motion(xy: np.ndarray, default_rad: float) -> np.ndarray:
    """Headings (P,) of a track's positions (P, 2), in time order, from the direction of motion.

    At each point the chord runs from the last point at least half of ``HEADING_CHORD_M`` behind (by
    path length) to the first at least as far ahead, shortened at the track's ends. Where it is
    shorter than half of that chord, the vehicle stands and keeps the heading of the nearest moving
    point; ``default_rad`` when the whole track stands still.
    """
    xy = np.asarray(xy, dtype=float)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    half = HEADING_CHORD_M / 2
    back = np.clip(np.searchsorted(s, s - half, side="right") - 1, 0, len(s) - 1)
    ahead = np.clip(np.searchsorted(s, s + half, side="left"), 0, len(s) - 1)
    chord = xy[ahead] - xy[back]
    moving = np.linalg.norm(chord, axis=1) >= half
    if not moving.any():
        return np.full(len(xy), float(default_rad))
    heading = np.arctan2(chord[:, 1], chord[:, 0])
    idx = np.flatnonzero(moving)
    nearest = idx[np.clip(np.searchsorted(idx, np.arange(len(xy))), 0, len(idx) - 1)]
    earlier = idx[np.clip(np.searchsorted(idx, np.arange(len(xy))) - 1, 0, len(idx) - 1)]
    # Of the moving points before and after each standing point, take the closer in time.
    pick = np.where(np.abs(earlier - np.arange(len(xy))) < np.abs(nearest - np.arange(len(xy))), earlier, nearest)
    return np.where(moving, heading, heading[pick])
