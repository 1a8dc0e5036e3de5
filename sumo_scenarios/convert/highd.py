"""highD recordings (levelX CSV, 25 Hz, a straight highway seen from above) into conplan recordings,
with a straight multi-lane SUMO net built from the recording's lane markings.

highD's frame is the video image's: x to the right, y DOWN, and a track row's ``x, y`` is the top-left
corner of the vehicle's axis-aligned box, ``width`` its extent along x (the vehicle's length) and
``height`` its extent along y (its width). The map frame here is the same with y negated (y up), and
a box centre is ``(x + width / 2, -(y + height / 2))``. ``drivingDirection`` 1 are the upper lanes,
driving towards -x; 2 the lower lanes, driving towards +x. ``upperLaneMarkings`` and
``lowerLaneMarkings`` are the image y of each carriageway's markings, outermost first for the upper.
The heading is that of the velocity, or of the driving direction when the vehicle is slower than
``HEADING_MIN_SPEED_MPS``.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_scenarios.convert.csvread import MAX_ACCEL_MPS2, MAX_POSITION_M, MAX_SIZE_M, Range
from sumo_scenarios.convert.levelx import check_levelx_ranges, kinds_of, read_levelx
from sumo_scenarios.convert.output import ConversionResult, resolve_split, write_converted
from sumo_scenarios.convert.samples import samples_to_log
from sumo_scenarios.errors import DataError
from sumo_scenarios.extract import ExtractConfig
from sumo_scenarios.recording import RecordingMeta

RECORDING_META = {"id": "int", "frameRate": "float", "locationId": "int", "speedLimit": "float",
                  "upperLaneMarkings": "str", "lowerLaneMarkings": "str"}
TRACKS_META = {"id": "int", "width": "float", "height": "float", "initialFrame": "int", "finalFrame": "int",
               "numFrames": "int", "class": "str", "drivingDirection": "int"}
TRACKS = {"frame": "int", "id": "int", "x": "float", "y": "float", "width": "float", "height": "float",
          "xVelocity": "float", "yVelocity": "float", "xAcceleration": "float", "yAcceleration": "float"}
"""The columns read (others in the files are ignored)."""
SIZE = Range(0.0, MAX_SIZE_M, "m", lo_open=True)
TRACK_RANGES = {"x": Range(-MAX_POSITION_M, MAX_POSITION_M, "m"), "y": Range(-MAX_POSITION_M, MAX_POSITION_M, "m"),
                "width": SIZE, "height": SIZE,
                **dict.fromkeys(("xAcceleration", "yAcceleration"), Range(-MAX_ACCEL_MPS2, MAX_ACCEL_MPS2, "m/s^2"))}
"""What the tracks file's columns may physically hold (speeds and frames: levelx.check_levelx_ranges)."""

HEADING_MIN_SPEED_MPS = 0.5
"""Below this the velocity's direction is noise; the driving direction gives the heading."""
DIRECTION_HEADING_RAD = {1: np.pi, 2: 0.0}
ROAD_MARGIN_M = 10.0
"""How far the road reaches beyond the first and last vehicle box, so that no track starts or ends
on the dead-end junction at an end of the road."""
DEFAULT_SPEED_MPS = 130.0 / 3.6
"""Lane speed where highD gives no limit (speedLimit -1): the German autobahn's advisory speed."""
LICENCE = "highD dataset (levelXdata): non-commercial research use under its terms of use"


def parse_markings(text: str, path: Path, column: str) -> np.ndarray:
    """The ';'-separated image y values (m) of a carriageway's lane markings, increasing, at least two."""
    try:
        values = np.array([float(v) for v in text.split(";") if v.strip()], dtype=float)
    except ValueError as exc:
        raise DataError(path, column, "';'-separated numbers (m)", repr(text)) from exc
    if len(values) < 2 or not np.isfinite(values).all() or (np.diff(values) <= 0).any():
        raise DataError(path, column, "at least two increasing ';'-separated y values (m)", repr(text))
    return values


def highway_net(upper: np.ndarray, lower: np.ndarray, x_range: tuple[float, float], speed_mps: float,
                out_net: Path) -> Path:
    """A straight net between ``x_range``: the upper carriageway towards -x, the lower towards +x,
    one lane between each pair of neighbouring markings (image y, flipped to y up here)."""
    from sumo_scenarios.netbuild import build_plain_net

    x0, x1 = x_range
    # SUMO's lane 0 is the rightmost in the driving direction. Towards -x (upper) the right side is
    # +y up, i.e. the smallest image y: the first marking pair. Towards +x (lower) it is the last pair.
    upper_widths = np.diff(upper)
    lower_widths = np.diff(lower)[::-1]
    yc_upper, yc_lower = -(upper[0] + upper[-1]) / 2, -(lower[0] + lower[-1]) / 2
    nodes = [
        {"id": "upper_start", "x": x1, "y": yc_upper}, {"id": "upper_end", "x": x0, "y": yc_upper},
        {"id": "lower_start", "x": x0, "y": yc_lower}, {"id": "lower_end", "x": x1, "y": yc_lower},
    ]

    def edge(eid: str, start: str, end: str, widths: np.ndarray) -> dict:
        return {"id": eid, "from": start, "to": end, "numLanes": len(widths), "speed": round(speed_mps, 3),
                "spreadType": "center",  # lanes spread evenly about the carriageway's centre line
                "lanes": [{"index": i, "width": round(float(w), 3)} for i, w in enumerate(widths)]}

    edges = [edge("upper", "upper_start", "upper_end", upper_widths),
             edge("lower", "lower_start", "lower_end", lower_widths)]
    return build_plain_net(nodes, edges, out_net)


def convert_highd(
    recording: str | Path,
    out_dir: str | Path,
    *,
    split: str | None = None,
    family: str = "trafficjams",
    traffic: str = "recorded",
    notes: str = "",
    step_s: float = 0.1,
    source: str | None = None,
    licence: str = LICENCE,
    extract_config: ExtractConfig | None = None,
    force: bool = False,
) -> ConversionResult:
    """Convert highD recording ``recording`` (the file prefix, e.g. ``data/01``) into the recording
    directory ``out_dir`` (its name is the recording id), with a net built from its lane markings.

    ``source`` overrides "highD", ``traffic="generated"`` and ``notes`` describe files written in the
    highD format by a generator; ``extract_config`` says how scenarios are cut (default ExtractConfig()).
    """
    out_dir = Path(out_dir)
    rec = read_levelx(recording, RECORDING_META, TRACKS_META, TRACKS, "id")
    meta_path = rec.files.recording_meta
    check_levelx_ranges(rec, TRACK_RANGES, {"width": SIZE, "height": SIZE}, ("xVelocity", "yVelocity"))
    rate_hz = float(rec.meta["frameRate"])
    upper = parse_markings(rec.meta["upperLaneMarkings"], meta_path, "upperLaneMarkings")
    lower = parse_markings(rec.meta["lowerLaneMarkings"], meta_path, "lowerLaneMarkings")
    tm = rec.tracks_meta.reset_index(drop=True)
    bad_dir = ~tm["drivingDirection"].isin(list(DIRECTION_HEADING_RAD)).to_numpy()
    if bad_dir.any():
        i = int(np.flatnonzero(bad_dir)[0])
        raise DataError(rec.files.tracks_meta, "drivingDirection", "1 (upper lanes) or 2 (lower lanes)",
                        f"{tm['drivingDirection'].iloc[i]} on line {i + 2}")
    per_track = pd.DataFrame({
        "kind": kinds_of(tm["class"], rec.files.tracks_meta),
        "length": tm["width"].to_numpy(),
        "width": tm["height"].to_numpy(),
        "heading": tm["drivingDirection"].map(DIRECTION_HEADING_RAD).to_numpy(dtype=float),
    }, index=tm["id"].to_numpy())
    tr = rec.tracks
    static = per_track.loc[tr["id"].to_numpy()]
    vx, vy = tr["xVelocity"].to_numpy(), -tr["yVelocity"].to_numpy()
    speed = np.hypot(vx, vy)
    heading = np.where(speed >= HEADING_MIN_SPEED_MPS, np.arctan2(vy, vx), static["heading"].to_numpy())
    samples = pd.DataFrame({
        "agent_id": tr["id"].astype(str).to_numpy(),
        "kind": static["kind"].to_numpy(),
        "length": static["length"].to_numpy(),
        "width": static["width"].to_numpy(),
        "t": tr["frame"].to_numpy() / rate_hz,
        "x": tr["x"].to_numpy() + tr["width"].to_numpy() / 2,
        "y": -(tr["y"].to_numpy() + tr["height"].to_numpy() / 2),
        "heading": heading,
        "speed": speed,
        "vx": vx,
        "vy": vy,
        "ax": tr["xAcceleration"].to_numpy(),
        "ay": -tr["yAcceleration"].to_numpy(),
    })
    log = samples_to_log(samples, 1.0 / rate_hz, step_s, source=rec.files.tracks)
    x_range = (float(tr["x"].min()) - ROAD_MARGIN_M, float((tr["x"] + tr["width"]).max()) + ROAD_MARGIN_M)
    limit = float(rec.meta["speedLimit"])
    recording_id = out_dir.name
    meta = RecordingMeta(
        id=recording_id, family=family, source=source or "highD", traffic=traffic, frame_rate_hz=1.0 / step_s,
        map_file="", licence=licence, split=resolve_split(recording_id, split), notes=notes,
    )
    report_notes = (f"highD recording {rec.meta['id']} at location {rec.meta['locationId']}: "
                    f"{len(upper) - 1} + {len(lower) - 1} lanes over x {x_range[0]:.0f}..{x_range[1]:.0f} m, "
                    f"{rate_hz:g} Hz resampled to {step_s:g} s",)
    with tempfile.TemporaryDirectory(prefix="conplan-highd-map-") as tmp:
        net = highway_net(upper, lower, x_range, limit if limit > 0 else DEFAULT_SPEED_MPS, Path(tmp) / "map.net.xml")
        return write_converted(out_dir, meta, log, net, source_file=rec.files.tracks, notes=report_notes,
                               extract_config=extract_config, force=force)
