"""The levelX drone datasets' CSV layout (inD, rounD, highD): one recording is three files sharing a
prefix, ``NN_recordingMeta.csv``, ``NN_tracksMeta.csv`` and ``NN_tracks.csv``, read here with the
shared checks of ``csvread``; plus the class names of all three datasets mapped to conplan kinds.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_scenarios.convert.csvread import (
    FRAME_RATE_HZ,
    MAX_SPEED_MPS,
    Range,
    check_ranges,
    check_span,
    first_duplicate,
    line_of,
    read_csv,
)
from sumo_scenarios.errors import DataError

FILE_SUFFIXES = ("_recordingMeta.csv", "_tracksMeta.csv", "_tracks.csv")

LEVELX_KIND: dict[str, str] = {
    # inD
    "car": "car",
    "truck_bus": "truck",  # inD does not tell trucks from buses; a truck is the safer size guess
    "bicycle": "bicycle",
    "pedestrian": "pedestrian",
    # rounD adds these (highD's "Car" and "Truck" are read lower-cased)
    "van": "car",
    "truck": "truck",
    "trailer": "truck",
    "bus": "bus",
    "motorcycle": "motorcycle",
}
"""conplan kind of each levelX class (compared lower-case)."""


@dataclass(frozen=True)
class LevelXFiles:
    """The three files of one recording."""

    recording_meta: Path
    tracks_meta: Path
    tracks: Path

    @staticmethod
    def of(prefix: str | Path) -> LevelXFiles:
        """The files of recording ``prefix`` (``data/07``), also given as one of its files' paths."""
        text = str(prefix)
        for suffix in FILE_SUFFIXES:
            if text.endswith(suffix):
                text = text[: -len(suffix)]
        return LevelXFiles(*(Path(text + suffix) for suffix in FILE_SUFFIXES))


@dataclass(frozen=True)
class LevelXRecording:
    """The parsed tables of one recording; ``meta`` is recordingMeta's single row."""

    files: LevelXFiles
    meta: dict
    tracks_meta: pd.DataFrame = field(repr=False)
    tracks: pd.DataFrame = field(repr=False)


def read_levelx(prefix: str | Path, recording_meta: Mapping[str, str], tracks_meta: Mapping[str, str],
                tracks: Mapping[str, str], track_id: str) -> LevelXRecording:
    """Read and check the three files of a levelX recording.

    The column maps ({name: kind}, see csvread) are the dataset's; ``track_id`` names the track id
    column (inD: trackId, highD: id). Checks beyond the columns: recordingMeta has one row; a track id
    appears once in tracksMeta; every track in tracks is listed in tracksMeta; a (track, frame) pair
    appears once.
    """
    files = LevelXFiles.of(prefix)
    rec = read_csv(files.recording_meta, recording_meta, what="levelX recordingMeta file")
    if len(rec) != 1:
        raise DataError(files.recording_meta, None, "exactly one data row", f"{len(rec)} rows")
    tm = read_csv(files.tracks_meta, tracks_meta, what="levelX tracksMeta file")
    dup = first_duplicate(tm, [track_id])
    if dup is not None:
        raise DataError(files.tracks_meta, track_id, "each track listed once",
                        f"track {tm[track_id].iloc[dup]} again on line {dup + 2}")
    tr = read_csv(files.tracks, tracks, what="levelX tracks file")
    unknown = ~tr[track_id].isin(tm[track_id]).to_numpy()
    if unknown.any():
        i = int(np.flatnonzero(unknown)[0])
        raise DataError(files.tracks, track_id, f"a track listed in {files.tracks_meta.name}",
                        f"track {tr[track_id].iloc[i]} on line {i + 2}")
    dup = first_duplicate(tr, [track_id, "frame"])
    if dup is not None:
        raise DataError(files.tracks, "frame", "one row per track and frame",
                        f"track {tr[track_id].iloc[dup]} frame {tr['frame'].iloc[dup]} again on line {dup + 2}")
    return LevelXRecording(files, rec.iloc[0].to_dict(), tm, tr)


def check_levelx_ranges(rec: LevelXRecording, track_ranges: Mapping[str, Range], meta_ranges: Mapping[str, Range],
                        velocities: tuple[str, ...]) -> None:
    """The physical checks of a levelX recording: the frame rate (FRAME_RATE_HZ), the tracksMeta
    columns of ``meta_ranges``, the tracks columns of ``track_ranges``, speeds of the ``velocities``
    columns up to MAX_SPEED_MPS, and frames from 0 spanning at most MAX_RECORDING_S."""
    check_ranges(pd.DataFrame([rec.meta]), {"frameRate": FRAME_RATE_HZ}, rec.files.recording_meta, line_of)
    check_ranges(rec.tracks_meta, meta_ranges, rec.files.tracks_meta, line_of)
    speed = Range(-MAX_SPEED_MPS, MAX_SPEED_MPS, "m/s")
    check_ranges(rec.tracks, {**track_ranges, **dict.fromkeys(velocities, speed)}, rec.files.tracks, line_of)
    check_span(rec.tracks["frame"].to_numpy() / float(rec.meta["frameRate"]), rec.files.tracks, "frame", line_of)


def kinds_of(classes: pd.Series, source: Path) -> np.ndarray:
    """conplan kinds of levelX class names; an unknown class is a DataError naming its line."""
    lower = classes.str.lower()
    unknown = ~lower.isin(LEVELX_KIND).to_numpy()
    if unknown.any():
        i = int(np.flatnonzero(unknown)[0])
        raise DataError(source, "class", f"a levelX class ({', '.join(LEVELX_KIND)})",
                        f"{classes.iloc[i]!r} on line {i + 2}")
    return lower.map(LEVELX_KIND).to_numpy(dtype=object)
