"""SMARTS traffic histories (``.shf``, SQLite) into a conplan recording on a SUMO net.

Tables read: ``Vehicle(id, type, length, width, height, is_ego_vehicle)`` and ``Trajectory(vehicle_id,
sim_time, position_x, position_y, heading_rad, speed, lane_id)``. As SMARTS writes them (its history
generator moves NGSIM's front-bumper positions back by half a length), positions are the vehicle's
centre, in metres, in the net's frame; ``heading_rad`` is 0 = north, counter-clockwise, so that
conplan's heading (0 = east) is ``heading_rad + pi/2``; ``sim_time`` in seconds. Vehicle ``type`` codes
as SMARTS decodes them: 1 motorcycle, 2 car, 3 truck, 4 pedestrian (or bicycle, which SMARTS does not
tell apart). Time 0 of the log is the history's first ``sim_time`` (of the vehicles converted, when
only some are).
"""

from __future__ import annotations

import sqlite3
from collections.abc import Callable, Collection
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_scenarios.convert.csvread import (
    MAX_POSITION_M,
    MAX_SIZE_M,
    MAX_SPEED_MPS,
    Range,
    check_ranges,
    check_span,
    first_duplicate,
    parse_columns,
)
from sumo_scenarios.convert.output import ConversionResult, resolve_split, write_converted
from sumo_scenarios.convert.samples import fill_sizes, samples_to_log
from sumo_scenarios.convert.userxml import parse_user_xml
from sumo_scenarios.errors import DataError, require_file
from sumo_scenarios.recording import RecordingMeta

VEHICLE_COLUMNS = {"id": "int", "type": "int", "length": "float", "width": "float"}
TRAJECTORY_COLUMNS = {"vehicle_id": "int", "sim_time": "float", "position_x": "float", "position_y": "float",
                      "heading_rad": "float", "speed": "float"}
VEHICLE_RANGES = dict.fromkeys(("length", "width"), Range(0.0, MAX_SIZE_M, "m"))
"""Pedestrians may have no size (0: samples.fill_sizes)."""
TRAJECTORY_RANGES = {**dict.fromkeys(("position_x", "position_y"), Range(-MAX_POSITION_M, MAX_POSITION_M, "m")),
                     "speed": Range(0.0, MAX_SPEED_MPS, "m/s")}
TYPE_KIND = {1: "motorcycle", 2: "car", 3: "truck", 4: "pedestrian"}
HEADING_OFFSET_RAD = np.pi / 2
"""SMARTS headings are measured from north (+y), conplan's from east (+x)."""
DEFAULT_PERIOD_S = 0.1
"""SMARTS histories step at 0.1 s; used when no track has two samples to measure it from."""
LICENCE = "SMARTS traffic history (MIT); NGSIM source data is US DOT public data"


def _read_table(db: sqlite3.Connection, path: Path, table: str, columns: dict[str, str]) -> pd.DataFrame:
    found = [row[1] for row in db.execute(f"PRAGMA table_info({table})")]
    if not found:
        raise DataError(path, table, "a SMARTS traffic history with this table", "no such table")
    for col in columns:
        if col not in found:
            raise DataError(path, f"{table}.{col}", f"a column of table {table}", f"columns {found}")
    raw = pd.read_sql_query(f"SELECT {', '.join(columns)} FROM {table}", db)
    if raw.empty:
        raise DataError(path, table, f"at least one row in table {table}", "none")
    return parse_columns(raw, columns, path, table_row(table))


def table_row(table: str) -> Callable[[int], str]:
    """Where row ``i`` of a table is, for messages ("row 5 of table Trajectory")."""
    return lambda i: f"row {i + 1} of table {table}"


def read_history(shf_path: str | Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The checked Vehicle and Trajectory tables of a SMARTS history, opened read-only."""
    path = require_file(shf_path, "SMARTS traffic history (.shf)")
    try:
        db = sqlite3.connect(f"file:{path.resolve()}?mode=ro", uri=True)
    except sqlite3.Error as exc:
        raise DataError(path, None, "a SQLite database", str(exc)) from exc
    try:
        vehicles = _read_table(db, path, "Vehicle", VEHICLE_COLUMNS)
        trajectory = _read_table(db, path, "Trajectory", TRAJECTORY_COLUMNS)
    except (sqlite3.DatabaseError, pd.errors.DatabaseError) as exc:
        raise DataError(path, None, "a SMARTS traffic history (SQLite)", str(exc)) from exc
    finally:
        db.close()
    return vehicles, trajectory


@dataclass(frozen=True)
class HistoryLog:
    """A SMARTS history as a conplan log, with the counts the conversion report gives."""

    log: pd.DataFrame
    vehicles: int  # in the log
    history_vehicles: int  # in the file
    samples: int  # Trajectory rows of the vehicles in the log
    filled_sizes: int  # pedestrians given a typical size


def history_log(shf_path: str | Path, *, step_s: float = 0.1,
                vehicle_ids: Collection[int] | None = None) -> HistoryLog:
    """The checked SMARTS history ``shf_path`` resampled to a log at ``step_s``; with ``vehicle_ids``,
    of those vehicles only (each must be in the file). Time 0 is the first ``sim_time`` of the
    vehicles kept."""
    path = Path(shf_path)
    vehicles, traj = read_history(path)
    dup = first_duplicate(vehicles, ["id"])
    if dup is not None:
        raise DataError(path, "Vehicle.id", "each vehicle once", f"{vehicles['id'].iloc[dup]} again in row {dup + 1}")
    unknown = ~vehicles["type"].isin(list(TYPE_KIND)).to_numpy()
    if unknown.any():
        i = int(np.flatnonzero(unknown)[0])
        raise DataError(path, "Vehicle.type", "1 (motorcycle), 2 (car), 3 (truck) or 4 (pedestrian)",
                        f"{vehicles['type'].iloc[i]} in row {i + 1}")
    missing = ~traj["vehicle_id"].isin(vehicles["id"]).to_numpy()
    if missing.any():
        i = int(np.flatnonzero(missing)[0])
        raise DataError(path, "Trajectory.vehicle_id", "a vehicle of table Vehicle",
                        f"{traj['vehicle_id'].iloc[i]} in row {i + 1}")
    dup = first_duplicate(traj, ["vehicle_id", "sim_time"])
    if dup is not None:
        raise DataError(path, "Trajectory.sim_time", "one row per vehicle and time",
                        f"vehicle {traj['vehicle_id'].iloc[dup]} again in row {dup + 1}")
    check_ranges(vehicles, VEHICLE_RANGES, path, table_row("Vehicle"))
    check_ranges(traj, TRAJECTORY_RANGES, path, table_row("Trajectory"))
    check_span(traj["sim_time"].to_numpy(), path, "Trajectory.sim_time", table_row("Trajectory"))
    history_vehicles = len(vehicles)
    if vehicle_ids is not None:
        wanted = sorted({int(v) for v in vehicle_ids})
        absent = sorted(set(wanted) - set(vehicles["id"].tolist()))
        if not wanted or absent:
            raise DataError(path, "Vehicle.id", "vehicle ids to keep that the history holds",
                            f"{absent[:5]} not in it" if absent else "no id")
        vehicles = vehicles[vehicles["id"].isin(wanted)].reset_index(drop=True)
        traj = traj[traj["vehicle_id"].isin(wanted)].reset_index(drop=True)
    kinds = vehicles["type"].map(TYPE_KIND)
    lengths, widths, filled = fill_sizes(kinds, vehicles["length"], vehicles["width"], str(path),
                                         table_row("Vehicle"))
    per_vehicle = pd.DataFrame({"kind": kinds.to_numpy(), "length": lengths, "width": widths},
                               index=vehicles["id"].to_numpy())
    static = per_vehicle.loc[traj["vehicle_id"].to_numpy()]
    samples = pd.DataFrame({
        "agent_id": traj["vehicle_id"].astype(str).to_numpy(),
        "kind": static["kind"].to_numpy(),
        "length": static["length"].to_numpy(),
        "width": static["width"].to_numpy(),
        "t": traj["sim_time"].to_numpy(),
        "x": traj["position_x"].to_numpy(),
        "y": traj["position_y"].to_numpy(),
        "heading": traj["heading_rad"].to_numpy() + HEADING_OFFSET_RAD,
        "speed": traj["speed"].to_numpy(),
    })
    log = samples_to_log(samples, source_period(samples), step_s, source=path)
    return HistoryLog(log, len(vehicles), history_vehicles, len(traj), filled)


def convert_smarts(
    shf_path: str | Path,
    net_path: str | Path,
    out_dir: str | Path,
    *,
    split: str | None = None,
    family: str = "ngsim",
    traffic: str = "recorded",
    notes: str = "",
    step_s: float = 0.1,
    licence: str = LICENCE,
    vehicle_ids: Collection[int] | None = None,
    force: bool = False,
) -> ConversionResult:
    """Convert a SMARTS traffic history on the SUMO net ``net_path`` (in the history's frame) into the
    recording directory ``out_dir`` (its name is the recording id); with ``vehicle_ids``, only those
    vehicles of the history."""
    out_dir = Path(out_dir)
    path = Path(shf_path)
    history = history_log(path, step_s=step_s, vehicle_ids=vehicle_ids)
    net_path = require_file(net_path, "SUMO net (.net.xml)")
    parse_user_xml(net_path, "SUMO net (.net.xml)", "net")
    recording_id = out_dir.name
    meta = RecordingMeta(
        id=recording_id, family=family, source="SMARTS", traffic=traffic, frame_rate_hz=1.0 / step_s,
        map_file="", licence=licence, split=resolve_split(recording_id, split), notes=notes,
    )
    kept = (f"{history.vehicles} of its {history.history_vehicles} vehicles" if vehicle_ids is not None
            else f"{history.vehicles} vehicles")
    report_notes = (f"SMARTS history {path.name}: {kept}, {history.samples} samples",)
    if history.filled_sizes:
        report_notes += (f"typical sizes given to {history.filled_sizes} pedestrians without a size",)
    return write_converted(out_dir, meta, history.log, net_path, source_file=path, notes=report_notes,
                           inputs=(net_path,), force=force)


def source_period(samples: pd.DataFrame) -> float:
    """The history's sample period: the median time between consecutive samples of a vehicle."""
    ordered = samples.sort_values(["agent_id", "t"])
    dt = ordered.groupby("agent_id")["t"].diff().to_numpy()
    dt = dt[np.isfinite(dt) & (dt > 0)]
    return float(np.round(np.median(dt), 6)) if len(dt) else DEFAULT_PERIOD_S
