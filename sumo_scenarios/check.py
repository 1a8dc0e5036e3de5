"""Validating a recording directory before it is used: everything that would make an episode fail
or mislead, found at once and reported as errors (unusable) or warnings (usable, but look).

Errors: metadata, net or log that cannot be read; log columns missing or of the wrong kind; NaN or
infinite values; unknown kinds or non-positive sizes; an agent twice in a frame; times off the frame
grid or a frame rate that disagrees with the metadata; fewer than ``MIN_INSIDE_SHARE`` of vehicle
positions on the drivable area; a scenario whose ego is missing, whose window (history included)
leaves the ego's gap-free track, whose route names lanes the net lacks, or whose ego overlaps another
agent at the start. Warnings: gaps in tracks, vehicles off the map (below ``WARN_INSIDE_SHARE``
inside), other agents overlapping each other at a scenario's start, a scenario split that differs
from the recording's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import shapely

from sumo_scenarios.errors import DataError
from sumo_scenarios.geometry import boxes_overlap
from sumo_scenarios.log import KINDS, REQUIRED_COLUMNS, VEHICLE_KINDS, frame_period_s, validate_log
from sumo_scenarios.recording import Recording, load_recording
from sumo_scenarios.roadmap import RoadMap, load_roadmap

MIN_INSIDE_SHARE = 0.9
WARN_INSIDE_SHARE = 0.99
"""Vehicle box centres on the drivable area: below 90 % the map and the log do not fit each other
(a wrong frame or origin); below 99 % some tracks leave the map (parking lots, lanes the map lacks)."""
TIME_TOLERANCE_S = 1e-6
FRAME_RATE_TOLERANCE = 1e-3
"""Relative difference allowed between the metadata's frame rate and the log's."""
MAX_EXAMPLES = 3
"""How many offending scenarios or agents one message names."""


@dataclass(frozen=True)
class CheckReport:
    """Errors make a recording unusable; warnings are worth a look. ``figures`` are what was measured."""

    path: Path
    errors: tuple[str, ...]
    warnings: tuple[str, ...]
    figures: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.errors

    def format(self) -> str:
        head = "OK" if self.ok else f"{len(self.errors)} error(s)"
        lines = [f"{self.path}: {head}, {len(self.warnings)} warning(s)"]
        lines += [f"  error: {e}" for e in self.errors]
        lines += [f"  warning: {w}" for w in self.warnings]
        lines += [f"  {k}: {_fmt(v)}" for k, v in self.figures.items()]
        return "\n".join(lines)


def _fmt(v: float) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _examples(items: list[str]) -> str:
    more = f" and {len(items) - MAX_EXAMPLES} more" if len(items) > MAX_EXAMPLES else ""
    return ", ".join(items[:MAX_EXAMPLES]) + more


def check_recording(path: str | Path) -> CheckReport:
    """Check the recording directory ``path`` (see the module docstring for what is checked)."""
    path = Path(path)
    errors: list[str] = []
    warnings: list[str] = []
    figures: dict[str, float] = {}

    def done() -> CheckReport:
        return CheckReport(path, tuple(errors), tuple(warnings), figures)

    try:
        rec = load_recording(path)
    except DataError as exc:
        errors.append(str(exc))
        return done()
    try:
        raw = pd.read_parquet(rec.root / "log.parquet")
    except Exception as exc:  # pyarrow raises several types for a corrupt file
        errors.append(f"log.parquet: cannot be read ({type(exc).__name__}: {exc})")
        return done()
    errors += _schema_errors(raw)
    if errors:
        return done()
    try:
        log = validate_log(raw, rec.root / "log.parquet")
    except DataError as exc:
        errors.append(str(exc))
        return done()
    figures.update(rows=len(log), agents=int(log["agent_id"].nunique()), scenarios=len(rec.scenarios))
    errors += _time_errors(log, rec)
    warnings += _gap_warnings(log)
    try:
        roadmap = load_roadmap(rec.net_path)
    except DataError as exc:
        errors.append(str(exc))
        return done()
    vehicles = log[log["kind"].isin(VEHICLE_KINDS)]
    if len(vehicles):
        inside = shapely.contains_xy(roadmap.drivable_area, vehicles["x"].to_numpy(), vehicles["y"].to_numpy())
        share = float(inside.mean())
        figures["vehicle_inside_share"] = share
        off = sorted(vehicles.loc[~inside, "agent_id"].unique().tolist())
        if share < MIN_INSIDE_SHARE:
            errors.append(f"only {share:.1%} of vehicle positions lie on the drivable area (at least "
                          f"{MIN_INSIDE_SHARE:.0%} expected: is the map in the log's frame?)")
        elif share < WARN_INSIDE_SHARE:
            warnings.append(f"{1 - share:.1%} of vehicle positions lie off the drivable area, "
                            f"{len(off)} vehicles: {_examples(off)}")
    scenario_errors, scenario_warnings = _scenario_problems(log, rec, roadmap)
    return CheckReport(path, tuple(errors + scenario_errors), tuple(warnings + scenario_warnings), figures)


def _schema_errors(raw: pd.DataFrame) -> list[str]:
    """Missing columns, non-numbers, NaN and infinities, unknown kinds, bad sizes, duplicates."""
    missing = [c for c in REQUIRED_COLUMNS if c not in raw.columns]
    if missing:
        return [f"log: missing column(s) {', '.join(missing)}"]
    if raw.empty:
        return ["log: no rows"]
    errors = []
    numeric = [c for c, dtype in REQUIRED_COLUMNS.items() if dtype != "string"]
    numeric += [c for c in ("vx", "vy", "ax", "ay") if c in raw.columns]
    for col in numeric:
        values = pd.to_numeric(raw[col], errors="coerce").to_numpy(dtype=float)
        bad = ~np.isfinite(values)
        if bad.any():
            errors.append(f"log column {col}: {int(bad.sum())} value(s) that are no finite number "
                          f"(first in row {int(np.flatnonzero(bad)[0])})")
    unknown = sorted(set(raw["kind"].astype(str)) - set(KINDS))
    if unknown:
        errors.append(f"log column kind: unknown kind(s) {', '.join(unknown)} (expected one of {', '.join(KINDS)})")
    for col in ("length", "width"):
        nonpos = pd.to_numeric(raw[col], errors="coerce").to_numpy(dtype=float) <= 0
        if nonpos.any():
            errors.append(f"log column {col}: {int(nonpos.sum())} non-positive size(s)")
    dup = raw.duplicated(["frame", "agent_id"]).to_numpy()
    if dup.any():
        i = int(np.flatnonzero(dup)[0])
        errors.append(f"log: {int(dup.sum())} duplicate (frame, agent_id) row(s), first agent "
                      f"{raw['agent_id'].iloc[i]!r} in frame {raw['frame'].iloc[i]}")
    return errors


def _time_errors(log: pd.DataFrame, rec: Recording) -> list[str]:
    period = frame_period_s(log)
    f0 = int(log["frame"].min())
    t0 = float(log.loc[log["frame"] == f0, "t"].iloc[0])
    off = np.abs(log["t"].to_numpy() - (t0 + (log["frame"].to_numpy() - f0) * period)) > TIME_TOLERANCE_S
    errors = []
    if off.any():
        errors.append(f"log: {int(off.sum())} row(s) whose t is off the {period:g} s frame grid")
    rate = 1.0 / period
    if abs(rate - rec.meta.frame_rate_hz) > FRAME_RATE_TOLERANCE * rec.meta.frame_rate_hz:
        errors.append(f"recording.json: frame_rate_hz {rec.meta.frame_rate_hz:g} but the log runs at {rate:g} Hz")
    return errors


def _gap_warnings(log: pd.DataFrame) -> list[str]:
    ordered = log.sort_values(["agent_id", "frame"])
    jump = ordered.groupby("agent_id")["frame"].diff().to_numpy() > 1
    if not jump.any():
        return []
    agents = sorted(ordered.loc[jump, "agent_id"].unique().tolist())
    return [f"{int(jump.sum())} time gap(s) within {len(agents)} track(s): {_examples(agents)}"]


def _scenario_problems(log: pd.DataFrame, rec: Recording, roadmap: RoadMap) -> tuple[list[str], list[str]]:
    errors: dict[str, list[str]] = {}
    warnings: dict[str, list[str]] = {}
    period = frame_period_s(log)
    by_agent = {a: g.sort_values("frame") for a, g in log.groupby("agent_id", sort=False)}
    by_frame = {f: g for f, g in log.groupby("frame", sort=False)}
    for sc in rec.scenarios:
        track = by_agent.get(sc.ego_id)
        if track is None:
            errors.setdefault("ego missing from the log", []).append(sc.id)
            continue
        t = track["t"].to_numpy()
        window = (t >= sc.start_s - sc.history_s - TIME_TOLERANCE_S) & (t <= sc.end_s + TIME_TOLERANCE_S)
        frames = track["frame"].to_numpy()[window]
        expected = int(round((sc.end_s - sc.start_s + sc.history_s) / period)) + 1
        if not sc.end_s > sc.start_s or len(frames) != expected or (np.diff(frames) != 1).any():
            errors.setdefault("window (history included) outside the ego's gap-free track", []).append(sc.id)
            continue
        missing_lanes = [lid for lid in sc.route_lanes if lid not in roadmap.lanes]
        if missing_lanes or not sc.route_lanes:
            errors.setdefault("route lanes missing from the net", []).append(sc.id)
        if sc.split != rec.meta.split:
            warnings.setdefault(f"split differs from the recording's ({rec.meta.split})", []).append(sc.id)
        start_frame = int(frames[int(np.argmin(np.abs(t[window] - sc.start_s)))])
        at_start = by_frame[start_frame]
        boxes = at_start[["x", "y", "heading", "length", "width"]].to_numpy(dtype=float)
        overlap = np.triu(boxes_overlap(boxes[:, None, :], boxes[None, :, :]), k=1)
        is_ego = (at_start["agent_id"] == sc.ego_id).to_numpy()
        ego_hit = overlap[is_ego].any() or overlap[:, is_ego].any()
        if ego_hit:
            errors.setdefault("ego overlaps another agent at the start", []).append(sc.id)
        others = overlap & ~is_ego[:, None] & ~is_ego[None, :]
        if others.any():
            warnings.setdefault("other agents overlap each other at the start", []).append(
                f"{sc.id} ({int(others.sum())} pairs)")
    fmt = [f"{len(v)} scenario(s): {k}: {_examples(v)}" for k, v in errors.items()]
    return fmt, [f"{len(v)} scenario(s): {k}: {_examples(v)}" for k, v in warnings.items()]
