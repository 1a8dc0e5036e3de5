"""Writers of the levelX drone-dataset CSV formats (inD and highD): a conplan log written as the three
files of one recording (``NN_recordingMeta.csv``, ``NN_tracksMeta.csv``, ``NN_tracks.csv``) with
exactly the published columns, so that generated traffic enters conplan through the same converters
(sumo_scenarios.convert.ind, .highd) as the datasets do.

inD: the log's map frame is inD's local frame (x east, y north); ``xCenter, yCenter`` is the box
centre, ``heading`` degrees in [0, 360) counter-clockwise from +x; vulnerable road users (bicycles,
pedestrians) have width and length 0, as inD writes them. Frames and track ids count from 0.

highD: the image frame, x as in the map and y DOWN (``y_image = -y_map``, the inverse of the
converter's flip); a row's ``x, y`` is the top-left corner of the axis-aligned box, ``width`` the
vehicle's length and ``height`` its width. Frames and ids count from 1 (0 means "no vehicle" in the
neighbour columns). ``dhw`` is the gap from the front bumper to the preceding vehicle's rear bumper.

Velocities and accelerations come from the log's ``vx, vy, ax, ay`` where it has them, else from the
speed along the heading and its change between frames. Values are rounded to millimetres (3
decimals), SUMO's own output precision.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_scenarios.convert.levelx import LevelXFiles
from sumo_scenarios.errors import DataError
from sumo_scenarios.log import frame_period_s, validate_log

IND_RECORDING_META_COLUMNS = (
    "recordingId", "locationId", "frameRate", "speedLimit", "weekday", "startTime", "duration", "numTracks",
    "numVehicles", "numVRUs", "latLocation", "lonLocation", "xUtmOrigin", "yUtmOrigin", "orthoPxToMeter",
)
IND_TRACKS_META_COLUMNS = ("recordingId", "trackId", "initialFrame", "finalFrame", "numFrames", "width", "length",
                           "class")
IND_TRACKS_COLUMNS = (
    "recordingId", "trackId", "frame", "trackLifetime", "xCenter", "yCenter", "heading", "width", "length",
    "xVelocity", "yVelocity", "xAcceleration", "yAcceleration", "lonVelocity", "latVelocity", "lonAcceleration",
    "latAcceleration",
)
HIGHD_RECORDING_META_COLUMNS = (
    "id", "frameRate", "locationId", "speedLimit", "month", "weekDay", "startTime", "duration",
    "totalDrivenDistance", "totalDrivenTime", "numVehicles", "numCars", "numTrucks", "upperLaneMarkings",
    "lowerLaneMarkings",
)
HIGHD_TRACKS_META_COLUMNS = (
    "id", "width", "height", "initialFrame", "finalFrame", "numFrames", "class", "drivingDirection",
    "traveledDistance", "minXVelocity", "maxXVelocity", "meanXVelocity", "minDHW", "minTHW", "minTTC",
    "numLaneChanges",
)
HIGHD_TRACKS_COLUMNS = (
    "frame", "id", "x", "y", "width", "height", "xVelocity", "yVelocity", "xAcceleration", "yAcceleration",
    "frontSightDistance", "backSightDistance", "dhw", "thw", "ttc", "precedingXVelocity", "precedingId",
    "followingId", "leftPrecedingId", "leftAlongsideId", "leftFollowingId", "rightPrecedingId",
    "rightAlongsideId", "rightFollowingId", "laneId",
)
"""The published columns, in the published order (inD format 1.1, highD format)."""

IND_CLASS = {"car": "car", "truck": "truck_bus", "bus": "truck_bus", "bicycle": "bicycle",
             "pedestrian": "pedestrian"}
IND_VRU_CLASSES = frozenset({"bicycle", "pedestrian"})
HIGHD_CLASS = {"car": "Car", "truck": "Truck", "bus": "Truck"}
"""levelX class of each conplan kind; a kind missing here has no class in that dataset."""

DECIMALS = 3
LATLON_DECIMALS = 8  # 1e-8 degrees is about a millimetre
SCALE_DECIMALS = 8
NEIGHBOUR_CANDIDATES = 4
"""Vehicles looked at on each side in a neighbouring lane: enough to step past the cars beside a truck."""
_POSITION_SCALE = 1000  # mm: positions as integers for the lane-and-position sort key


@dataclass(frozen=True)
class IndRecordingInfo:
    """What an inD recordingMeta row says beyond what the log tells: the location and its frame."""

    recording_id: int
    location_id: int
    speed_limit_mps: float
    lat_lon: tuple[float, float]
    utm_origin_xy: tuple[float, float]
    ortho_px_to_meter: float
    weekday: str = ""
    start_time: str = ""


@dataclass(frozen=True)
class HighDRecordingInfo:
    """What a highD recordingMeta row says beyond the log: the location and the road's lane markings.

    Markings are image y (m, increasing) of each carriageway: upper (drivingDirection 1, towards -x)
    and lower (2, towards +x). ``section_x_m`` is the recorded stretch of road (image x), from which
    the sight distances are measured. ``speed_limit_mps`` -1 means none, as highD writes it.
    """

    recording_id: int
    location_id: int
    speed_limit_mps: float
    upper_lane_markings_m: tuple[float, ...]
    lower_lane_markings_m: tuple[float, ...]
    section_x_m: tuple[float, float]
    month: str = ""
    weekday: str = ""
    start_time: str = ""

    def __post_init__(self):
        for name in ("upper_lane_markings_m", "lower_lane_markings_m"):
            m = np.asarray(getattr(self, name), dtype=float)
            if len(m) < 2 or (np.diff(m) <= 0).any():
                raise DataError(None, name, "at least two increasing image y values (m)", repr(getattr(self, name)))
        if self.upper_lane_markings_m[-1] >= self.lower_lane_markings_m[0]:
            raise DataError(None, "lower_lane_markings_m", "the lower carriageway below the upper one (larger image y)",
                            f"{self.lower_lane_markings_m[0]} <= {self.upper_lane_markings_m[-1]}")
        if not self.section_x_m[1] > self.section_x_m[0]:
            raise DataError(None, "section_x_m", "a stretch with start < end", repr(self.section_x_m))


@dataclass(frozen=True)
class LevelXWritten:
    """The files written and the track id that each log agent got in them."""

    files: LevelXFiles
    track_ids: Mapping[str, int]


@dataclass(frozen=True)
class _Rows:
    """A validated log as arrays sorted by (track, frame), with the track of each row."""

    track: np.ndarray  # (R,) track index 0..N-1, in order of first appearance
    frame: np.ndarray  # (R,) frames counted from the log's first
    agent_ids: tuple[str, ...]  # (N,) log agent id of each track
    kinds: np.ndarray  # (N,) conplan kind of each track
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    ax: np.ndarray
    ay: np.ndarray
    length: np.ndarray  # (N,) per track
    width: np.ndarray  # (N,)
    period_s: float

    @property
    def rate_hz(self) -> float:
        return round(1.0 / self.period_s, 6)

    def first_rows(self) -> np.ndarray:
        return np.flatnonzero(np.r_[True, np.diff(self.track) != 0])


def _rows(log: pd.DataFrame, source: str, classes: Mapping[str, str], dataset: str) -> _Rows:
    clean = validate_log(log, source)
    unknown = sorted(set(clean["kind"].unique()) - set(classes))
    if unknown:
        raise DataError(source, "kind", f"kinds that {dataset} has a class for ({', '.join(classes)})", f"{unknown}")
    period = frame_period_s(clean)
    frame = clean["frame"].to_numpy() - int(clean["frame"].min())
    first = clean.groupby("agent_id", sort=True)["frame"].min()
    # Track ids in order of appearance, as the datasets number them.
    order = sorted(first.index, key=lambda a: (int(first[a]), a))
    track_of = {a: i for i, a in enumerate(order)}
    track = clean["agent_id"].map(track_of).to_numpy(dtype=np.int64)
    idx = np.lexsort((frame, track))
    track, frame = track[idx], frame[idx]
    take = clean.iloc[idx]
    heading = take["heading"].to_numpy(dtype=float)
    speed = take["speed"].to_numpy(dtype=float)
    if {"vx", "vy"} <= set(take.columns):
        vx, vy = take["vx"].to_numpy(dtype=float), take["vy"].to_numpy(dtype=float)
    else:
        vx, vy = speed * np.cos(heading), speed * np.sin(heading)
    if {"ax", "ay"} <= set(take.columns):
        ax, ay = take["ax"].to_numpy(dtype=float), take["ay"].to_numpy(dtype=float)
    else:
        ax, ay = _derivative(vx, track, frame, period), _derivative(vy, track, frame, period)
    firsts = np.flatnonzero(np.r_[True, np.diff(track) != 0])
    return _Rows(
        track=track, frame=frame, agent_ids=tuple(order), kinds=take["kind"].to_numpy(dtype=str)[firsts],
        x=take["x"].to_numpy(dtype=float), y=take["y"].to_numpy(dtype=float), heading=heading,
        vx=vx, vy=vy, ax=ax, ay=ay, length=take["length"].to_numpy(dtype=float)[firsts],
        width=take["width"].to_numpy(dtype=float)[firsts], period_s=period,
    )


def _derivative(values: np.ndarray, track: np.ndarray, frame: np.ndarray, dt: float) -> np.ndarray:
    """Time derivative of ``values`` along each track (rows sorted by track, frame): central where
    both neighbouring frames exist, one-sided at an end or a gap, 0 for a lone sample."""
    same_next = np.r_[(track[1:] == track[:-1]) & (frame[1:] == frame[:-1] + 1), False]
    same_prev = np.r_[False, same_next[:-1]]
    nxt = np.where(same_next, np.roll(values, -1), values)
    prv = np.where(same_prev, np.roll(values, 1), values)
    steps = same_next.astype(int) + same_prev.astype(int)
    return np.where(steps > 0, (nxt - prv) / (np.maximum(steps, 1) * dt), 0.0)


def _per_track(values: np.ndarray, track: np.ndarray, n: int, how: str) -> np.ndarray:
    out = np.full(n, np.inf if how == "min" else -np.inf)
    (np.minimum if how == "min" else np.maximum).at(out, track, values)
    return out


def _check_text(value: str, source: str, field: str) -> str:
    if any(c in value for c in ',"\n\r'):
        raise DataError(source, field, "text without commas, quotes or line breaks (levelX CSV has no quoting)",
                        repr(value))
    return value


def _write_csv(path: Path, columns: Sequence[str], data: Mapping[str, object]) -> None:
    """One CSV file with ``columns`` in that order (no quoting, as the datasets write them)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    arrays = []
    for col in columns:
        value = np.asarray(data[col])
        if value.dtype.kind == "f":
            value = np.round(value, DECIMALS) + 0.0  # + 0.0 turns -0.0 into 0.0
        arrays.append(pa.array(value))
    sink = pa.BufferOutputStream()
    pacsv.write_csv(pa.Table.from_arrays(arrays, names=list(columns)), sink,
                    write_options=pacsv.WriteOptions(include_header=False, quoting_style="none"))
    with open(path, "wb") as f:
        f.write((",".join(columns) + "\n").encode())
        f.write(sink.getvalue().to_pybytes())


def _write_recording(prefix: str | Path, tables: Sequence[tuple[Sequence[str], Mapping[str, object]]]) -> LevelXFiles:
    """Write the three tables (recordingMeta, tracksMeta, tracks) of ``prefix``: into a temporary
    directory first and renamed into place, so that a failure leaves no partial recording."""
    files = LevelXFiles.of(prefix)
    target = files.tracks.parent
    target.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=".levelx-", dir=target) as tmp:
        staged = [Path(tmp) / p.name for p in (files.recording_meta, files.tracks_meta, files.tracks)]
        for path, (columns, data) in zip(staged, tables, strict=True):
            _write_csv(path, columns, data)
        for path, final in zip(staged, (files.recording_meta, files.tracks_meta, files.tracks), strict=True):
            os.replace(path, final)
    return files


def write_ind(log: pd.DataFrame, prefix: str | Path, info: IndRecordingInfo) -> LevelXWritten:
    """Write ``log`` (a conplan log in inD's local frame) as inD recording ``prefix`` (e.g. ``out/07``).

    The frame rate is the log's. Kinds map to inD classes (truck and bus are both ``truck_bus``); a
    kind inD has no class for (motorcycle) is a DataError.
    """
    source = f"log for inD recording {prefix}"
    r = _rows(log, source, IND_CLASS, "inD")
    n = len(r.agent_ids)
    firsts = r.first_rows()
    initial = r.frame[firsts]
    final = _per_track(r.frame, r.track, n, "max").astype(np.int64)
    classes = np.array([IND_CLASS[k] for k in r.kinds])
    vru = np.isin(classes, list(IND_VRU_CLASSES))
    width = np.where(vru, 0.0, r.width)
    length = np.where(vru, 0.0, r.length)
    cos_h, sin_h = np.cos(r.heading), np.sin(r.heading)
    rec_id = np.full(len(r.track), info.recording_id, dtype=np.int64)
    tracks = {
        "recordingId": rec_id, "trackId": r.track, "frame": r.frame, "trackLifetime": r.frame - initial[r.track],
        "xCenter": r.x, "yCenter": r.y, "heading": np.round(np.degrees(r.heading) % 360.0, DECIMALS) % 360.0,
        "width": width[r.track], "length": length[r.track],
        "xVelocity": r.vx, "yVelocity": r.vy, "xAcceleration": r.ax, "yAcceleration": r.ay,
        "lonVelocity": r.vx * cos_h + r.vy * sin_h, "latVelocity": -r.vx * sin_h + r.vy * cos_h,
        "lonAcceleration": r.ax * cos_h + r.ay * sin_h, "latAcceleration": -r.ax * sin_h + r.ay * cos_h,
    }
    tracks_meta = {
        "recordingId": np.full(n, info.recording_id, dtype=np.int64), "trackId": np.arange(n, dtype=np.int64),
        "initialFrame": initial, "finalFrame": final, "numFrames": np.bincount(r.track, minlength=n),
        "width": width, "length": length, "class": classes,
    }
    recording_meta = {
        "recordingId": [info.recording_id], "locationId": [info.location_id], "frameRate": [r.rate_hz],
        "speedLimit": [info.speed_limit_mps], "weekday": [_check_text(info.weekday, source, "weekday")],
        "startTime": [_check_text(info.start_time, source, "startTime")],
        "duration": [(int(r.frame.max()) + 1) * r.period_s], "numTracks": [n], "numVehicles": [int((~vru).sum())],
        "numVRUs": [int(vru.sum())],
        # Kept exact: the generic rounding to millimetres would cut degrees and the pixel scale.
        "latLocation": np.array([f"{info.lat_lon[0]:.{LATLON_DECIMALS}f}"]),
        "lonLocation": np.array([f"{info.lat_lon[1]:.{LATLON_DECIMALS}f}"]),
        "xUtmOrigin": [info.utm_origin_xy[0]], "yUtmOrigin": [info.utm_origin_xy[1]],
        "orthoPxToMeter": np.array([f"{info.ortho_px_to_meter:.{SCALE_DECIMALS}f}"]),
    }
    files = _write_recording(prefix, [(IND_RECORDING_META_COLUMNS, recording_meta),
                                      (IND_TRACKS_META_COLUMNS, tracks_meta), (IND_TRACKS_COLUMNS, tracks)])
    return LevelXWritten(files, dict(zip(r.agent_ids, range(n), strict=True)))


@dataclass(frozen=True)
class _Neighbours:
    """highD's neighbours of every row, as row indices (-1: none)."""

    preceding: np.ndarray
    following: np.ndarray
    left: tuple[np.ndarray, np.ndarray, np.ndarray]  # preceding, alongside, following
    right: tuple[np.ndarray, np.ndarray, np.ndarray]


def _neighbours(frame: np.ndarray, direction: np.ndarray, lane: np.ndarray, xc: np.ndarray,
                half: np.ndarray) -> _Neighbours:
    """Preceding, following and left/right neighbours of every row (image x of the centre, ``half``
    the half length, lane ids >= 1).

    Rows are grouped by (frame, direction, lane) and sorted by x in a group; "ahead" is +x for
    direction 2 and -x for direction 1. In a neighbouring lane, a vehicle that overlaps the row's box
    along x is alongside (the nearest centre if several), the first one beyond those is preceding or
    following. Left is towards smaller image y for direction 2 and larger for direction 1.
    """
    n_lanes = int(lane.max()) + 2  # room for lane + 1 without reaching the next group
    base = (frame.astype(np.int64) * 3 + direction) * n_lanes
    xi = np.round((xc - xc.min()) * _POSITION_SCALE).astype(np.int64)
    span = int(xi.max()) + 2
    order = np.argsort((base + lane) * span + xi, kind="stable")
    skey = ((base + lane) * span + xi)[order]
    forward = np.where(direction == 2, 1, -1)
    rows = len(frame)

    def nearest(target_lane: np.ndarray, k: int, sign: np.ndarray, own_lane: bool) -> np.ndarray:
        """The row of the k-th vehicle beyond each row's x towards ``sign`` (+1: +x) in ``target_lane``.

        In its own lane a row skips itself; in another lane a vehicle at exactly its x counts as +x."""
        g = (base + target_lane) * span
        lo = np.searchsorted(skey, g, side="left")
        hi = np.searchsorted(skey, g + span, side="left")
        pos = np.where(sign > 0, np.searchsorted(skey, g + xi, side="right" if own_lane else "left") + k,
                       np.searchsorted(skey, g + xi, side="left") - 1 - k)
        return np.where((pos >= lo) & (pos < hi), order[np.clip(pos, 0, rows - 1)], -1)

    def side(target_lane: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        pre, fol = np.full(rows, -1), np.full(rows, -1)
        along, along_d = np.full(rows, -1), np.full(rows, np.inf)
        for sign, found_first in ((forward, pre), (-forward, fol)):
            for k in range(NEIGHBOUR_CANDIDATES):
                c = nearest(target_lane, k, sign, own_lane=False)
                found = c >= 0
                d = np.where(found, np.abs(xc[np.maximum(c, 0)] - xc), np.inf)
                overlaps = found & (d < half[np.maximum(c, 0)] + half)
                closer = overlaps & (d < along_d)
                along, along_d = np.where(closer, c, along), np.where(closer, d, along_d)
                clear = found & ~overlaps & (found_first < 0)
                found_first[clear] = c[clear]
        return pre, along, fol

    # Driving towards +x (direction 2) the left is smaller image y, a smaller lane id; towards -x larger.
    left_lane = lane + np.where(direction == 2, -1, 1)
    right_lane = lane - np.where(direction == 2, -1, 1)
    return _Neighbours(preceding=nearest(lane, 0, forward, own_lane=True),
                       following=nearest(lane, 0, -forward, own_lane=True),
                       left=side(left_lane), right=side(right_lane))


def _markings_text(markings: Sequence[float]) -> str:
    return ";".join(f"{round(float(v), DECIMALS):g}" for v in markings)


def write_highd(log: pd.DataFrame, prefix: str | Path, info: HighDRecordingInfo) -> LevelXWritten:
    """Write ``log`` (a conplan log in the map frame of sumo_scenarios.convert.highd: image x, y up)
    as highD recording ``prefix``.

    A track's driving direction is where its heading points on average (2: towards +x). Kinds map to highD's
    Car and Truck (a bus is a Truck); any other kind is a DataError.
    """
    source = f"log for highD recording {prefix}"
    r = _rows(log, source, HIGHD_CLASS, "highD")
    n = len(r.agent_ids)
    ids = r.track + 1
    frame = r.frame + 1
    # By the heading, not the velocity: a vehicle that stands throughout still faces its way.
    mean_cos = np.bincount(r.track, weights=np.cos(r.heading), minlength=n) / np.bincount(r.track, minlength=n)
    direction_of = np.where(mean_cos >= 0, 2, 1)
    direction = direction_of[r.track]
    length, width = r.length[r.track], r.width[r.track]
    y_img = -r.y
    vx_img, vy_img = r.vx, -r.vy
    markings = np.concatenate([info.upper_lane_markings_m, info.lower_lane_markings_m])
    # Lane j lies between markings j-1 and j of both carriageways' markings in image order: the upper
    # carriageway's lanes are 2..len(upper), the median is a lane id of its own, as in highD.
    lane = np.searchsorted(markings, y_img, side="right") + 1
    nb = _neighbours(frame, direction, lane, r.x, length / 2)

    def id_of(rows: np.ndarray) -> np.ndarray:
        return np.where(rows >= 0, ids[np.maximum(rows, 0)], 0)

    has_pre = nb.preceding >= 0
    pre = np.maximum(nb.preceding, 0)
    forward = np.where(direction == 2, 1.0, -1.0)
    gap = np.where(has_pre, forward * (r.x[pre] - r.x) - (length[pre] + length) / 2, 0.0)
    dhw = np.maximum(gap, 0.0)
    speed_along = forward * vx_img
    closing = speed_along - forward * vx_img[pre]
    thw = np.where(has_pre & (speed_along > 0), dhw / np.maximum(speed_along, 1e-9), 0.0)
    ttc = np.where(has_pre & (closing > 0), dhw / np.maximum(closing, 1e-9), 0.0)
    x0, x1 = info.section_x_m
    front_sight = np.where(direction == 2, x1 - r.x, r.x - x0)
    tracks = {
        "frame": frame, "id": ids, "x": r.x - length / 2, "y": y_img - width / 2, "width": length, "height": width,
        "xVelocity": vx_img, "yVelocity": vy_img, "xAcceleration": r.ax, "yAcceleration": -r.ay,
        "frontSightDistance": front_sight, "backSightDistance": (x1 - x0) - front_sight,
        "dhw": dhw, "thw": thw, "ttc": ttc, "precedingXVelocity": np.where(has_pre, vx_img[pre], 0.0),
        "precedingId": id_of(nb.preceding), "followingId": id_of(nb.following),
        "leftPrecedingId": id_of(nb.left[0]), "leftAlongsideId": id_of(nb.left[1]),
        "leftFollowingId": id_of(nb.left[2]), "rightPrecedingId": id_of(nb.right[0]),
        "rightAlongsideId": id_of(nb.right[1]), "rightFollowingId": id_of(nb.right[2]),
        "laneId": lane,
    }
    step = np.r_[0.0, np.hypot(np.diff(r.x), np.diff(r.y))]
    step[r.first_rows()] = 0.0
    traveled = np.bincount(r.track, weights=step, minlength=n)
    num_frames = np.bincount(r.track, minlength=n)
    lane_changes = np.r_[False, (np.diff(lane) != 0) & (np.diff(r.track) == 0)]

    def min_valid(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
        m = _per_track(np.where(valid, values, np.inf), r.track, n, "min")
        return np.where(np.isfinite(m), m, -1.0)  # highD writes -1 where a track never had the value

    classes = np.array([HIGHD_CLASS[k] for k in r.kinds])
    tracks_meta = {
        "id": np.arange(1, n + 1), "width": r.length, "height": r.width,
        "initialFrame": frame[r.first_rows()], "finalFrame": _per_track(frame, r.track, n, "max").astype(np.int64),
        "numFrames": num_frames, "class": classes, "drivingDirection": direction_of, "traveledDistance": traveled,
        "minXVelocity": _per_track(np.abs(vx_img), r.track, n, "min"),
        "maxXVelocity": _per_track(np.abs(vx_img), r.track, n, "max"),
        "meanXVelocity": np.bincount(r.track, weights=np.abs(vx_img), minlength=n) / num_frames,
        "minDHW": min_valid(dhw, has_pre), "minTHW": min_valid(thw, thw > 0), "minTTC": min_valid(ttc, ttc > 0),
        "numLaneChanges": np.bincount(r.track, weights=lane_changes, minlength=n).astype(np.int64),
    }
    recording_meta = {
        "id": [info.recording_id], "frameRate": [r.rate_hz], "locationId": [info.location_id],
        "speedLimit": [info.speed_limit_mps], "month": [_check_text(info.month, source, "month")],
        "weekDay": [_check_text(info.weekday, source, "weekDay")],
        "startTime": [_check_text(info.start_time, source, "startTime")],
        "duration": [(int(r.frame.max()) + 1) * r.period_s], "totalDrivenDistance": [float(traveled.sum())],
        "totalDrivenTime": [float(num_frames.sum() * r.period_s)], "numVehicles": [n],
        "numCars": [int((classes == "Car").sum())], "numTrucks": [int((classes == "Truck").sum())],
        "upperLaneMarkings": [_markings_text(info.upper_lane_markings_m)],
        "lowerLaneMarkings": [_markings_text(info.lower_lane_markings_m)],
    }
    files = _write_recording(prefix, [(HIGHD_RECORDING_META_COLUMNS, recording_meta),
                                      (HIGHD_TRACKS_META_COLUMNS, tracks_meta), (HIGHD_TRACKS_COLUMNS, tracks)])
    return LevelXWritten(files, dict(zip(r.agent_ids, range(1, n + 1), strict=True)))
