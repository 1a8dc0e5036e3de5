"""A recording (a SUMO net + a log + metadata) and the scenarios cut from it, as a directory on disk.

Layout of a recording directory::

    recording.json   metadata and the list of scenarios
    log.parquet      the log (see sumo_scenarios.log)
    <map>.net.xml    the SUMO net, in the log's frame
    signals.parquet  optional: the traffic lights' states over time (see sumo_scenarios.signals)
    additional.add.xml  optional: the user's traffic-light programs, vTypes and the like, which
                     every episode loads (see sumo_scenarios.sumo_config)
"""

from __future__ import annotations

import functools
import json
import shutil
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

import pandas as pd

from sumo_scenarios.errors import DataError, require_file
from sumo_scenarios.log import read_log, validate_log
from sumo_scenarios.roadmap import RoadMap, load_roadmap
from sumo_scenarios.signals import SIGNALS_FILE, SignalTimeline, read_signals, validate_signals
from sumo_scenarios.sumo_config import ADDITIONAL_FILE
from sumo_scenarios.tracks import Tracks, tracks_from_log

SPLITS = ("train", "val", "test")
FORMAT_VERSION = 1


@dataclass(frozen=True)
class RecordingMeta:
    """Where a recording comes from. ``traffic`` says whether the agents were recorded or generated."""

    id: str
    family: str
    source: str
    traffic: str  # "recorded" or "generated"
    frame_rate_hz: float
    map_file: str  # file name inside the recording directory
    licence: str
    split: str = "train"
    origin_latlon: tuple[float, float] | None = None
    notes: str = ""

    def __post_init__(self):
        if self.traffic not in ("recorded", "generated"):
            raise DataError(None, "traffic", "'recorded' or 'generated'", repr(self.traffic))
        if self.split not in SPLITS:
            raise DataError(None, "split", f"one of {SPLITS}", repr(self.split))
        if not self.frame_rate_hz > 0:
            raise DataError(None, "frame_rate_hz", "a positive frame rate", repr(self.frame_rate_hz))


ALLOWANCE_FRACTION = 0.25
ALLOWANCE_MIN_S = 2.0


def allowance_s(duration_s: float) -> float:
    """How long after its end an episode of ``duration_s`` goes on for an ego that has not arrived yet
    (a planner a little slower than the expert still succeeds): ALLOWANCE_FRACTION of the episode, at
    least ALLOWANCE_MIN_S."""
    return max(ALLOWANCE_MIN_S, ALLOWANCE_FRACTION * duration_s)


@dataclass(frozen=True)
class Scenario:
    """One closed-loop episode's definition: the ego, its time window and its goal.

    The planner takes over at ``start_s`` with ``history_s`` of log behind it, and the episode ends at
    ``end_s``. The goal is the ego's logged final pose; its route is the lanes of its logged path.
    """

    id: str
    recording_id: str
    ego_id: str
    start_s: float
    end_s: float
    history_s: float
    goal_xy: tuple[float, float]
    goal_heading_rad: float
    route_lanes: tuple[str, ...]
    split: str = "train"

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    @property
    def allowance_s(self) -> float:
        """How long after ``end_s`` the ego may still arrive (``allowance_s`` of the duration)."""
        return allowance_s(self.duration_s)

    @staticmethod
    def from_dict(d: dict, source: str | Path = "<scenario>") -> Scenario:
        try:
            return Scenario(
                id=str(d["id"]),
                recording_id=str(d["recording_id"]),
                ego_id=str(d["ego_id"]),
                start_s=float(d["start_s"]),
                end_s=float(d["end_s"]),
                history_s=float(d["history_s"]),
                goal_xy=(float(d["goal_xy"][0]), float(d["goal_xy"][1])),
                goal_heading_rad=float(d["goal_heading_rad"]),
                route_lanes=tuple(str(v) for v in d["route_lanes"]),
                split=str(d.get("split", "train")),
            )
        except KeyError as exc:
            raise DataError(source, str(exc.args[0]), "a scenario field") from exc
        except (TypeError, ValueError) as exc:
            raise DataError(source, "scenarios", "scenario fields of the right type", str(exc)) from exc


@dataclass(frozen=True)
class Recording:
    """A recording directory opened for use; the log and road map load on first access."""

    root: Path
    meta: RecordingMeta
    scenarios: tuple[Scenario, ...] = field(repr=False)

    @property
    def net_path(self) -> Path:
        return self.root / self.meta.map_file

    @property
    def log(self) -> pd.DataFrame:
        return _cached_log(str(self.root / "log.parquet"))

    def tracks(self, dt_s: float) -> Tracks:
        """The whole log as dense tracks at step ``dt_s`` (built once per log file and step)."""
        return _cached_tracks(str(self.root / "log.parquet"), dt_s)

    @property
    def roadmap(self) -> RoadMap:
        return load_roadmap(self.net_path)

    @property
    def additional_path(self) -> Path | None:
        """The SUMO additional file that episodes load (None when the recording has none)."""
        path = self.root / ADDITIONAL_FILE
        return path if path.is_file() else None

    def vtypes(self) -> dict[str, str]:
        """Agent id -> the SUMO vType it was recorded with, for the agents whose vType the recording's
        additional file defines (its own vTypes, which SUMO's drivers then keep)."""
        if self.additional_path is None or "vtype" not in self.log.columns:
            return {}
        return _cached_vtypes(str(self.root / "log.parquet"), str(self.additional_path))

    @property
    def signals(self) -> SignalTimeline | None:
        """The logged traffic-light states (None when the recording has no signal log)."""
        path = self.root / SIGNALS_FILE
        return _cached_signals(str(path)) if path.is_file() else None

    def scenario(self, scenario_id: str) -> Scenario:
        for sc in self.scenarios:
            if sc.id == scenario_id:
                return sc
        raise KeyError(f"{self.root}: no scenario {scenario_id!r}")


@functools.lru_cache(maxsize=8)
def _cached_log(path: str) -> pd.DataFrame:
    return read_log(path)


@functools.lru_cache(maxsize=8)
def _cached_vtypes(log_path: str, additional_path: str) -> dict[str, str]:
    import xml.etree.ElementTree as ET

    defined = {el.get("id") for el in ET.parse(additional_path).getroot().iter("vType")}
    first = _cached_log(log_path).drop_duplicates("agent_id")
    return {a: v for a, v in zip(first["agent_id"], first["vtype"], strict=True) if v in defined}


@functools.lru_cache(maxsize=8)
def _cached_signals(path: str) -> SignalTimeline:
    return SignalTimeline(read_signals(path))


@functools.lru_cache(maxsize=8)
def _cached_tracks(path: str, dt_s: float) -> Tracks:
    log = _cached_log(path)
    return tracks_from_log(log, float(log["t"].min()), float(log["t"].max()), dt_s, source=path)


def load_recording(root: str | Path) -> Recording:
    """Open a recording directory, checking that its metadata, net and log are there."""
    root = Path(root)
    meta_path = require_file(root / "recording.json", "recording metadata (recording.json)")
    try:
        doc = json.loads(meta_path.read_text())
    except json.JSONDecodeError as exc:
        raise DataError(meta_path, None, "valid JSON", str(exc)) from exc
    try:
        m = doc["meta"]
        origin = m.get("origin_latlon")
        meta = RecordingMeta(
            id=str(m["id"]), family=str(m["family"]), source=str(m["source"]), traffic=str(m["traffic"]),
            frame_rate_hz=float(m["frame_rate_hz"]), map_file=str(m["map_file"]), licence=str(m["licence"]),
            split=str(m.get("split", "train")), origin_latlon=tuple(origin) if origin else None,
            notes=str(m.get("notes", "")),
        )
    except KeyError as exc:
        raise DataError(meta_path, f"meta.{exc.args[0]}", "a recording metadata field") from exc
    require_file(root / meta.map_file, "SUMO net (.net.xml)")
    require_file(root / "log.parquet", "log (Parquet)")
    scenarios = tuple(Scenario.from_dict(d, meta_path) for d in doc.get("scenarios", []))
    return Recording(root, meta, scenarios)


def write_recording(
    root: str | Path,
    meta: RecordingMeta,
    log: pd.DataFrame,
    net_file: str | Path,
    scenarios: list[Scenario] | tuple[Scenario, ...] = (),
    signals: pd.DataFrame | None = None,
    additional_file: str | Path | None = None,
) -> Recording:
    """Write a recording directory atomically: everything goes to a temporary sibling, then is renamed.

    ``signals`` is the traffic lights' log (sumo_scenarios.signals), if there is one, and
    ``additional_file`` the SUMO additional file that episodes load. Nothing partial is left behind
    when validation fails.
    """
    root = Path(root)
    net_file = require_file(net_file, "SUMO net (.net.xml)")
    clean = validate_log(log, f"log of recording {meta.id}")
    lights = None if signals is None else validate_signals(signals, f"signals of recording {meta.id}")
    root.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{root.name}.", dir=root.parent))
    try:
        shutil.copyfile(net_file, tmp / meta.map_file)
        clean.to_parquet(tmp / "log.parquet", index=False)
        if lights is not None:
            lights.to_parquet(tmp / SIGNALS_FILE, index=False)
        if additional_file is not None:
            shutil.copyfile(additional_file, tmp / ADDITIONAL_FILE)
        doc = {
            "format_version": FORMAT_VERSION,
            "meta": asdict(meta),
            "scenarios": [asdict(s) for s in scenarios],
        }
        (tmp / "recording.json").write_text(json.dumps(doc, indent=1))
        if root.exists():
            shutil.rmtree(root)
        tmp.replace(root)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    _cached_log.cache_clear()
    _cached_tracks.cache_clear()
    _cached_signals.cache_clear()
    _cached_vtypes.cache_clear()
    return load_recording(root)
