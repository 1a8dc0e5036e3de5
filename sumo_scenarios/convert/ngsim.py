"""NGSIM vehicle trajectories (US-101, I-80; the "Next Generation Simulation Vehicle Trajectories"
CSV) into a conplan recording on a SUMO net that the user provides.

The CSV is in feet, feet per second and milliseconds at 10 Hz. Per its data dictionary ``Local_Y`` is
the distance of the vehicle's FRONT centre from the section's entry edge along the direction of
travel, and ``Local_X`` its lateral distance from the section's left-most edge (to the right of the
direction of travel). The map frame here is the section's own, right-handed, in metres::

    x = Local_Y,   y = -Local_X          (x along the road, y to the left of travel)

then, if given, ``transform = (dx_m, dy_m, rotation_rad)`` rotates that frame by ``rotation_rad``
counter-clockwise and shifts it by ``(dx, dy)``, so that the positions land in the net's frame. The
heading comes from the motion of the front point (NGSIM gives none); the box centre is half a
length behind the front along it. ``v_Class`` 1 is a motorcycle, 2 a car, 3 a truck.
"""

from __future__ import annotations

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
    line_of,
    read_csv,
)
from sumo_scenarios.convert.output import ConversionResult, resolve_split, write_converted
from sumo_scenarios.convert.samples import heading_from_motion, samples_to_log
from sumo_scenarios.convert.userxml import parse_user_xml
from sumo_scenarios.errors import DataError, require_file
from sumo_scenarios.recording import RecordingMeta

COLUMNS = {"Vehicle_ID": "int", "Frame_ID": "int", "Global_Time": "float", "Local_X": "float",
           "Local_Y": "float", "v_length": "float", "v_Width": "float", "v_Class": "int", "v_Vel": "float"}
"""The columns read (others in the file are ignored); ``Location`` too when filtering by location."""
M_PER_FT = 0.3048
PERIOD_S = 0.1
"""NGSIM frames are 0.1 s apart (Global_Time in milliseconds)."""
FT_RANGE = MAX_POSITION_M / M_PER_FT
RANGES = {"Local_X": Range(-FT_RANGE, FT_RANGE, "ft"), "Local_Y": Range(-FT_RANGE, FT_RANGE, "ft"),
          **dict.fromkeys(("v_length", "v_Width"), Range(0.0, MAX_SIZE_M / M_PER_FT, "ft", lo_open=True)),
          "v_Vel": Range(0.0, MAX_SPEED_MPS / M_PER_FT, "ft/s")}
"""What the columns may physically hold (Global_Time: csvread.check_span, in milliseconds)."""
V_CLASS_KIND = {1: "motorcycle", 2: "car", 3: "truck"}
LICENCE = "NGSIM (US Department of Transportation, FHWA): public data"


def ngsim_samples(table: pd.DataFrame, transform: tuple[float, float, float]) -> pd.DataFrame:
    """Samples (see samples.samples_to_log) of a checked NGSIM table, in metres, in the map frame."""
    dx, dy, rot = transform
    c, s = np.cos(rot), np.sin(rot)
    pieces = []
    for vid, g in table.sort_values(["Vehicle_ID", "Global_Time"]).groupby("Vehicle_ID", sort=True):
        front = np.stack([g["Local_Y"].to_numpy(), -g["Local_X"].to_numpy()], axis=1) * M_PER_FT
        front = front @ np.array([[c, s], [-s, c]]) + np.array([dx, dy])
        heading = heading_from_motion(front, default_rad=rot)  # standing all along: along the road
        length = g["v_length"].to_numpy() * M_PER_FT
        centre = front - (length / 2)[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=1)
        pieces.append(pd.DataFrame({
            "agent_id": str(vid),
            "kind": g["v_Class"].map(V_CLASS_KIND).to_numpy(),
            "length": length,
            "width": g["v_Width"].to_numpy() * M_PER_FT,
            "t": g["Global_Time"].to_numpy() / 1000.0,
            "x": centre[:, 0],
            "y": centre[:, 1],
            "heading": heading,
            "speed": g["v_Vel"].to_numpy() * M_PER_FT,
        }))
    return pd.concat(pieces, ignore_index=True)


def convert_ngsim(
    csv_path: str | Path,
    net_path: str | Path,
    out_dir: str | Path,
    *,
    transform: tuple[float, float, float] = (0.0, 0.0, 0.0),
    location: str | None = None,
    split: str | None = None,
    family: str = "ngsim",
    traffic: str = "recorded",
    notes: str = "",
    step_s: float = PERIOD_S,
    licence: str = LICENCE,
    force: bool = False,
) -> ConversionResult:
    """Convert an NGSIM trajectory CSV on the SUMO net ``net_path`` into the recording directory
    ``out_dir`` (its name is the recording id).

    ``location`` keeps only the rows of one ``Location`` (the combined file holds several);
    ``transform`` is (dx_m, dy_m, rotation_rad) from the section frame to the net's.
    """
    out_dir = Path(out_dir)
    csv_path = Path(csv_path)
    columns = {**COLUMNS, "Location": "str"} if location is not None else COLUMNS
    table = read_csv(csv_path, columns, what="NGSIM trajectory CSV")
    if location is not None:
        table = table[table["Location"].str.lower() == location.lower()]
        if table.empty:
            raise DataError(csv_path, "Location", f"rows of location {location!r}", "none")
    unknown = ~table["v_Class"].isin(list(V_CLASS_KIND)).to_numpy()
    if unknown.any():
        i = int(np.flatnonzero(unknown)[0])
        raise DataError(csv_path, "v_Class", "1 (motorcycle), 2 (car) or 3 (truck)",
                        f"{table['v_Class'].iloc[i]} on line {table.index[i] + 2}")
    def line(i: int) -> str:  # row i of those kept, on its line of the file
        return line_of(int(table.index[i]))

    check_ranges(table, RANGES, csv_path, line)
    check_span(table["Global_Time"].to_numpy() / 1000.0, csv_path, "Global_Time", line)
    dup = first_duplicate(table, ["Vehicle_ID", "Global_Time"])
    if dup is not None:
        raise DataError(csv_path, "Global_Time", "one row per vehicle and time (filter by Location if the file "
                        "holds several)", f"vehicle {table['Vehicle_ID'].iloc[dup]} again on line {table.index[dup] + 2}")
    if len(transform) != 3 or not np.isfinite(np.asarray(transform, dtype=float)).all():
        raise DataError(None, "transform", "three finite numbers dx_m, dy_m, rotation_rad", repr(transform))
    net_path = require_file(net_path, "SUMO net (.net.xml)")
    parse_user_xml(net_path, "SUMO net (.net.xml)", "net")
    log = samples_to_log(ngsim_samples(table, tuple(float(v) for v in transform)), PERIOD_S, step_s, source=csv_path)
    recording_id = out_dir.name
    meta = RecordingMeta(
        id=recording_id, family=family, source="NGSIM", traffic=traffic, frame_rate_hz=1.0 / step_s,
        map_file="", licence=licence, split=resolve_split(recording_id, split), notes=notes,
    )
    report_notes = (f"NGSIM {csv_path.name}" + (f" location {location}" if location else "")
                    + f": {table['Vehicle_ID'].nunique()} vehicles, transform {tuple(transform)}",)
    return write_converted(out_dir, meta, log, net_path, source_file=csv_path, notes=report_notes,
                           inputs=(net_path,), force=force)
