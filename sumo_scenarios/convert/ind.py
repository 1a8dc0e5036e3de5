"""inD and rounD recordings (levelX CSV, 25 Hz) with their map into a conplan recording.

Frame: the datasets' local frame (metres, x east, y north: ``xCenter, yCenter`` of the box centre),
kept as the map frame. ``heading`` is in degrees counter-clockwise from +x in that frame (the
dataset tools draw boxes with ``cos/sin(deg2rad(heading))`` in it), converted to radians; speed is
the norm of ``xVelocity, yVelocity``. Time 0 is the recording's first frame. Sizes are each track's
tracksMeta ``length, width``; pedestrians and bicycles, which have none, get typical sizes.

The map may be
- a lanelet2 ``.osm`` (converted by ``lanelet2_map``): by default projected to UTM in the zone of
  ``latLocation, lonLocation`` and shifted by ``xUtmOrigin, yUtmOrigin``, which is the datasets'
  local frame; with ``map_origin`` (lat, lon) instead lanelet2's frame centred on that origin;
- an OpenDRIVE ``.xodr`` already in the local frame (such as IGP2's inD maps), via netconvert;
- a SUMO ``.net.xml`` in the local frame, used as it is.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_scenarios.convert.csvread import MAX_ACCEL_MPS2, MAX_POSITION_M, MAX_SIZE_M, Range
from sumo_scenarios.convert.levelx import check_levelx_ranges, kinds_of, read_levelx
from sumo_scenarios.convert.output import ConversionResult, resolve_split, write_converted
from sumo_scenarios.convert.quality import centreline_agreement
from sumo_scenarios.convert.samples import fill_sizes, samples_to_log
from sumo_scenarios.convert.userxml import parse_user_xml
from sumo_scenarios.errors import DataError, require_file
from sumo_scenarios.recording import RecordingMeta

RECORDING_META = {
    "recordingId": "int", "locationId": "int", "frameRate": "float", "weekday": "str", "startTime": "str",
    "latLocation": "float", "lonLocation": "float", "xUtmOrigin": "float", "yUtmOrigin": "float",
}
TRACKS_META = {"recordingId": "int", "trackId": "int", "initialFrame": "int", "finalFrame": "int",
               "width": "float", "length": "float", "class": "str"}
TRACKS = {"recordingId": "int", "trackId": "int", "frame": "int", "xCenter": "float", "yCenter": "float",
          "heading": "float", "xVelocity": "float", "yVelocity": "float", "xAcceleration": "float",
          "yAcceleration": "float"}
"""The columns read (others in the files are ignored); ``startTime`` may be empty."""
SIZE = Range(0.0, MAX_SIZE_M, "m")
"""inD gives pedestrians and bicycles a size of 0 (samples.fill_sizes)."""
TRACK_RANGES = {**dict.fromkeys(("xCenter", "yCenter"), Range(-MAX_POSITION_M, MAX_POSITION_M, "m")),
                **dict.fromkeys(("xAcceleration", "yAcceleration"), Range(-MAX_ACCEL_MPS2, MAX_ACCEL_MPS2, "m/s^2"))}

ROUND_ONLY_CLASSES = frozenset({"van", "truck", "trailer", "bus", "motorcycle"})
ROUND_ONLY_LOCATIONS = frozenset({0})
"""How a recording tells rounD from inD: rounD's classes, or rounD's location 0 (inD's are 1-4)."""
LICENCE = {
    "inD": "inD dataset (levelXdata): non-commercial research use under its terms of use",
    "rounD": "rounD dataset (levelXdata): non-commercial research use under its terms of use",
}


def detect_source(classes: pd.Series, location_id: int) -> str:
    """"rounD" or "inD" for a recording with these class names and location."""
    if classes.str.lower().isin(ROUND_ONLY_CLASSES).any() or location_id in ROUND_ONLY_LOCATIONS:
        return "rounD"
    return "inD"


def convert_ind(
    recording: str | Path,
    map_path: str | Path,
    out_dir: str | Path,
    *,
    map_origin: tuple[float, float] | None = None,
    family: str = "ind",
    split: str | None = None,
    step_s: float = 0.1,
    traffic: str = "recorded",
    notes: str = "",
    source: str | None = None,
    licence: str | None = None,
    force: bool = False,
) -> ConversionResult:
    """Convert inD/rounD recording ``recording`` (the file prefix, e.g. ``data/07``) and its map into
    the recording directory ``out_dir``, whose name is the recording id.

    ``source`` overrides the detected "inD"/"rounD"; ``traffic="generated"`` and ``notes`` describe
    files written in inD format by a generator. Raises a DataError naming the file, column and line
    of bad input; ``out_dir`` is then left untouched.
    """
    out_dir = Path(out_dir)
    rec = read_levelx(recording, RECORDING_META, TRACKS_META, TRACKS, "trackId")
    meta_row = rec.meta
    check_levelx_ranges(rec, TRACK_RANGES, {"width": SIZE, "length": SIZE}, ("xVelocity", "yVelocity"))
    rate_hz = float(meta_row["frameRate"])
    for path, table in ((rec.files.tracks_meta, rec.tracks_meta), (rec.files.tracks, rec.tracks)):
        other = table["recordingId"].to_numpy() != int(meta_row["recordingId"])
        if other.any():
            i = int(np.flatnonzero(other)[0])
            raise DataError(path, "recordingId", f"recording {meta_row['recordingId']} (as in recordingMeta)",
                            f"{table['recordingId'].iloc[i]} on line {i + 2}")
    tm = rec.tracks_meta.reset_index(drop=True)
    kinds = kinds_of(tm["class"], rec.files.tracks_meta)
    lengths, widths, filled = fill_sizes(pd.Series(kinds), tm["length"], tm["width"], str(rec.files.tracks_meta),
                                         lambda i: f"line {i + 2}")
    per_track = pd.DataFrame({"kind": kinds, "length": lengths, "width": widths}, index=tm["trackId"].to_numpy())
    tr = rec.tracks
    static = per_track.loc[tr["trackId"].to_numpy()]
    samples = pd.DataFrame({
        "agent_id": tr["trackId"].astype(str).to_numpy(),
        "kind": static["kind"].to_numpy(),
        "length": static["length"].to_numpy(),
        "width": static["width"].to_numpy(),
        "t": tr["frame"].to_numpy() / rate_hz,
        "x": tr["xCenter"].to_numpy(),
        "y": tr["yCenter"].to_numpy(),
        "heading": np.radians(tr["heading"].to_numpy()),
        "speed": np.hypot(tr["xVelocity"].to_numpy(), tr["yVelocity"].to_numpy()),
        "vx": tr["xVelocity"].to_numpy(),
        "vy": tr["yVelocity"].to_numpy(),
        "ax": tr["xAcceleration"].to_numpy(),
        "ay": tr["yAcceleration"].to_numpy(),
    })
    log = samples_to_log(samples, 1.0 / rate_hz, step_s, source=rec.files.tracks)

    source = source or detect_source(tm["class"], int(meta_row["locationId"]))
    lat_lon = (float(meta_row["latLocation"]), float(meta_row["lonLocation"]))
    utm_offset = (float(meta_row["xUtmOrigin"]), float(meta_row["yUtmOrigin"]))
    recording_id = out_dir.name
    meta = RecordingMeta(
        id=recording_id,
        family=family,
        source=source,
        traffic=traffic,
        frame_rate_hz=1.0 / step_s,
        map_file="",
        licence=licence or LICENCE.get(source, LICENCE["inD"]),
        split=resolve_split(recording_id, split),
        origin_latlon=map_origin or lat_lon,
        notes=notes,
    )
    report_notes = (f"{source} recording {meta_row['recordingId']} at location {meta_row['locationId']} "
                    f"({meta_row['weekday'] or 'day unknown'}, start time {meta_row['startTime'] or 'unknown'}), "
                    f"{rate_hz:g} Hz resampled to {step_s:g} s",)
    if filled:
        report_notes += (f"typical sizes given to {filled} pedestrian/bicycle tracks without a size",)
    with tempfile.TemporaryDirectory(prefix="conplan-ind-map-") as tmp:
        net, agreement, map_notes = prepare_map(map_path, Path(tmp) / "map.net.xml",
                                                origin_latlon=map_origin or lat_lon,
                                                utm_offset_xy=None if map_origin else utm_offset)
        return write_converted(out_dir, meta, log, net, source_file=rec.files.tracks,
                               notes=report_notes + map_notes, lanelet_agreement=agreement,
                               inputs=(map_path,), force=force)


def prepare_map(map_path: str | Path, out_net: Path, *, origin_latlon: tuple[float, float],
                utm_offset_xy: tuple[float, float] | None) -> tuple[Path, float | None, tuple[str, ...]]:
    """A SUMO net for a lanelet2 .osm, an OpenDRIVE .xodr or a .net.xml map; for lanelet2 maps also
    the share of lanelet centre-line points that the net reproduces (quality.centreline_agreement);
    and notes for the report."""
    from sumo_scenarios.convert.lanelet2_map import build_lanelet2_net
    from sumo_scenarios.netbuild import run_netconvert
    from sumo_scenarios.roadmap import load_roadmap

    map_path = require_file(map_path, "map (lanelet2 .osm, OpenDRIVE .xodr or SUMO .net.xml)")
    name = map_path.name.lower()
    if name.endswith(".osm"):
        net, lmap = build_lanelet2_net(map_path, out_net, origin_latlon=origin_latlon, utm_offset_xy=utm_offset_xy)
        notes = ()
        if lmap.load_problems:
            notes = (f"lanelet2 reported {len(lmap.load_problems)} problem(s) loading {map_path.name}, "
                     f"first: {lmap.load_problems[0]}",)
        return net, centreline_agreement(load_roadmap(net), [ll.centre for ll in lmap.lanelets]), notes
    if name.endswith(".xodr"):
        parse_user_xml(map_path, "OpenDRIVE map (.xodr)", "OpenDRIVE")
        # Without --no-turnarounds netconvert adds a U-turn loop at every dead end of the arms: lanes
        # the real road does not have, which clutter the map the planner sees.
        return run_netconvert(["--opendrive-files", str(map_path), "--no-turnarounds"], out_net), None, ()
    if name.endswith(".net.xml"):
        parse_user_xml(map_path, "SUMO net (.net.xml)", "net")
        return map_path, None, ()
    raise DataError(map_path, None, "a map ending in .osm (lanelet2), .xodr (OpenDRIVE) or .net.xml (SUMO)",
                    f"'{map_path.suffix}'")
