"""Cutting scenarios out of a recording: which vehicle tracks can be an ego, over which windows.

Deterministic: the same log, map and configuration always give the same scenarios in the same order.
Also the deterministic assignment of a recording to a split, and a log-wide overlap check.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import pandas as pd

from sumo_scenarios.errors import DataError
from sumo_scenarios.geometry import boxes_overlap
from sumo_scenarios.log import VEHICLE_KINDS, frame_period_s, validate_log
from sumo_scenarios.recording import SPLITS, Scenario
from sumo_scenarios.roadmap import RoadMap
from sumo_scenarios.route import match_lanes

OVERLAP_CHUNK_ELEMENTS = 2_000_000
"""Pairs tested at once by ``overlapping_pairs`` (frames x agents x agents), to bound memory."""


@dataclass(frozen=True)
class ExtractConfig:
    """Which windows of which tracks become scenarios.

    ``history_s`` and ``horizon_s`` match the planner's (planner.scene.HISTORY_S, HORIZON_S);
    ``episode_s`` is the closed-loop episode. A track is cut every ``stride_s`` into at most
    ``max_per_agent`` scenarios.
    """

    history_s: float = 1.0
    horizon_s: float = 3.0
    episode_s: float = 8.0
    stride_s: float = 8.0
    min_travel_m: float = 10.0  # a parked or queued car is no ego: nothing to plan
    neighbour_radius_m: float = 30.0  # an ego alone on the map tests nothing about interaction
    max_per_agent: int = 3
    route_beyond_s: float = 10.0
    """The route follows the ego's logged path this long past ``end_s`` (where the log goes on), so that
    a planner near the end of the episode still knows where the road leads."""

    def __post_init__(self):
        for name in ("history_s", "horizon_s", "episode_s", "stride_s"):
            if not getattr(self, name) > 0:
                raise DataError(None, name, "a positive duration in seconds", repr(getattr(self, name)))
        if self.episode_s < self.horizon_s:
            # The ego's own track must hold a full horizon of labels for the first planning step.
            raise DataError(None, "episode_s", f"at least horizon_s ({self.horizon_s} s)", repr(self.episode_s))
        if self.min_travel_m < 0 or not self.neighbour_radius_m > 0:
            raise DataError(None, "min_travel_m/neighbour_radius_m", "a non-negative travel and a positive radius",
                            f"{self.min_travel_m}, {self.neighbour_radius_m}")
        if self.route_beyond_s < 0:
            raise DataError(None, "route_beyond_s", "a duration of at least 0 s", repr(self.route_beyond_s))
        if self.max_per_agent < 1:
            raise DataError(None, "max_per_agent", "at least 1", repr(self.max_per_agent))


@dataclass(frozen=True)
class _Frames:
    """A validated log as flat arrays sorted by frame, with the row range of each frame."""

    frame: np.ndarray
    agent: np.ndarray
    boxes: np.ndarray  # (R, 5) x, y, heading, length, width
    time_of: dict[int, float]

    def rows(self, first: int, last: int) -> slice:
        lo = int(np.searchsorted(self.frame, first, side="left"))
        hi = int(np.searchsorted(self.frame, last, side="right"))
        return slice(lo, hi)


def _segments(frames: np.ndarray) -> list[tuple[int, int]]:
    """(first index, last index) of each run of consecutive frames in a sorted frame array."""
    breaks = np.flatnonzero(np.diff(frames) != 1)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [len(frames) - 1]])
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def extract_scenarios(
    log: pd.DataFrame,
    roadmap: RoadMap,
    recording_id: str,
    split: str,
    config: ExtractConfig = ExtractConfig(),
) -> list[Scenario]:
    """The scenarios of one recording, sorted by (start time, ego id).

    An ego is a vehicle (car, truck, bus, motorcycle) whose track covers, without a gap,
    ``[start_s - history_s, end_s]`` with ``end_s = start_s + episode_s``. Because ``episode_s >=
    horizon_s``, that track also holds the full horizon after ``start_s`` that the first planning step's
    training labels need (planning steps after ``end_s - horizon_s`` may see a shorter logged future);
    windows are never placed past the end of the ego's track. A window counts when
    the ego moves at least ``min_travel_m`` (straight line from start to end), some other agent comes
    within ``neighbour_radius_m`` during the episode, the ego's box overlaps no other box at
    ``start_s``, and its logged path from ``start_s - history_s`` to ``end_s`` map-matches to a
    connected lane sequence (the route, which goes on along the logged path ``route_beyond_s`` past
    ``end_s`` where the track does). The goal is the ego's logged pose at ``end_s``. Windows start
    ``history_s`` after the track starts and repeat every ``stride_s``; at most ``max_per_agent`` per ego.
    """
    if split not in SPLITS:
        raise DataError(None, "split", f"one of {SPLITS}", repr(split))
    clean = validate_log(log, f"log of recording {recording_id}")
    dt = frame_period_s(clean)
    first_t = clean.groupby("frame", sort=True)["t"].first()
    data = _Frames(
        frame=clean["frame"].to_numpy(),
        agent=clean["agent_id"].to_numpy(dtype=object),
        boxes=clean[["x", "y", "heading", "length", "width"]].to_numpy(dtype=float),
        # Rounded to the microsecond so that ids and stored times do not carry float noise (0.30000000000000004).
        time_of=dict(zip(first_t.index.tolist(), np.round(first_t.to_numpy(dtype=float), 6).tolist(), strict=True)),
    )
    history_n = round(config.history_s / dt)
    episode_n = round(config.episode_s / dt)
    stride_n = max(1, round(config.stride_s / dt))

    scenarios = []
    vehicles = clean[clean["kind"].isin(VEHICLE_KINDS)]
    for ego_id, track in vehicles.groupby("agent_id", sort=True):
        track = track.sort_values("frame")
        tf = track["frame"].to_numpy()
        tb = track[["x", "y", "heading", "length", "width"]].to_numpy(dtype=float)
        found = 0
        for a, b in _segments(tf):
            start = a + history_n
            while start + episode_n <= b and found < config.max_per_agent:
                route_end = min(b, start + episode_n + round(config.route_beyond_s / dt))
                sc = _window(data, str(ego_id), tf, tb, start, history_n, episode_n, route_end, roadmap,
                             recording_id, split, config)
                if sc is not None:
                    scenarios.append(sc)
                    found += 1
                start += stride_n
    return sorted(scenarios, key=lambda s: (s.start_s, s.ego_id))


def _window(data: _Frames, ego_id: str, tf: np.ndarray, tb: np.ndarray, start: int, history_n: int,
            episode_n: int, route_end: int, roadmap: RoadMap, recording_id: str, split: str,
            config: ExtractConfig) -> Scenario | None:
    """The scenario of the ego window starting at track index ``start``, or None if a condition fails."""
    end = start + episode_n
    ego = tb[start:end + 1]  # (E+1, 5) from start_s to end_s, one row per frame
    if np.hypot(*(ego[-1, :2] - ego[0, :2])) < config.min_travel_m:
        return None
    rows = data.rows(int(tf[start]), int(tf[end]))
    others = data.agent[rows] != ego_id
    offs = data.frame[rows][others] - tf[start]
    d = np.hypot(*(data.boxes[rows][others, :2] - ego[offs, :2]).T)
    if not (d <= config.neighbour_radius_m).any():
        return None
    at_start = others & (data.frame[rows] == tf[start])
    if boxes_overlap(ego[0], data.boxes[rows][at_start]).any():
        return None
    path = tb[start - history_n:route_end + 1]
    lanes = match_lanes(roadmap, path[:, :2], path[:, 2])
    if not lanes:
        return None
    start_s = data.time_of[int(tf[start])]
    return Scenario(
        id=f"{recording_id}/{ego_id}@{start_s:.1f}",
        recording_id=recording_id,
        ego_id=ego_id,
        start_s=start_s,
        end_s=data.time_of[int(tf[end])],
        history_s=config.history_s,
        goal_xy=(float(ego[-1, 0]), float(ego[-1, 1])),
        goal_heading_rad=float(ego[-1, 2]),
        route_lanes=lanes,
        split=split,
    )


def split_for_recording(recording_id: str, fractions: tuple[float, float, float] = (0.7, 0.15, 0.15),
                        seed: int = 0) -> str:
    """The split (train, val, test) of a recording, from a stable hash of its id and ``seed``.

    Splits are made by recording so that no test traffic is seen in training.
    """
    f = np.asarray(fractions, dtype=float)
    if f.shape != (len(SPLITS),) or (f < 0).any() or abs(f.sum() - 1.0) > 1e-9:
        raise DataError(None, "fractions", f"{len(SPLITS)} non-negative fractions summing to 1", repr(fractions))
    digest = hashlib.sha256(f"{seed}:{recording_id}".encode()).digest()
    u = int.from_bytes(digest[:8], "big") / 2.0**64  # uniform in [0, 1)
    return SPLITS[min(int(np.searchsorted(np.cumsum(f), u, side="right")), len(SPLITS) - 1)]


def overlapping_pairs(log: pd.DataFrame) -> pd.DataFrame:
    """Every pair of agents whose boxes overlap in the same frame: columns frame, agent_a, agent_b
    (agent_a < agent_b). An empty table means the log is clean.
    """
    clean = validate_log(log)
    frame = clean["frame"].to_numpy()
    ids = clean["agent_id"].to_numpy(dtype=object)
    boxes = clean[["x", "y", "heading", "length", "width"]].to_numpy(dtype=float)
    uniq, first, counts = np.unique(frame, return_index=True, return_counts=True)
    slot = np.arange(len(frame)) - np.repeat(first, counts)  # rank of each row within its frame
    m = int(counts.max())
    padded = np.full((len(uniq), m, 5), np.nan)
    row_of = np.full((len(uniq), m), -1)
    f_idx = np.repeat(np.arange(len(uniq)), counts)
    padded[f_idx, slot] = boxes
    row_of[f_idx, slot] = np.arange(len(frame))
    upper = np.triu(np.ones((m, m), dtype=bool), k=1)
    chunk = max(1, OVERLAP_CHUNK_ELEMENTS // (m * m))
    hits = []
    for lo in range(0, len(uniq), chunk):
        p = padded[lo:lo + chunk]
        hit = boxes_overlap(p[:, :, None, :], p[:, None, :, :]) & upper
        fi, i, j = np.nonzero(hit)
        hits.append(np.stack([row_of[lo + fi, i], row_of[lo + fi, j]], axis=1))
    pairs = np.concatenate(hits) if hits else np.zeros((0, 2), dtype=int)
    a, b = ids[pairs[:, 0]], ids[pairs[:, 1]]
    swap = a > b
    return pd.DataFrame({
        "frame": frame[pairs[:, 0]],
        "agent_a": np.where(swap, b, a),
        "agent_b": np.where(swap, a, b),
    })


def replay_scenario(recording_id: str, log: pd.DataFrame, roadmap: RoadMap, history_s: float = 1.0,
                    split: str = "test") -> Scenario:
    """One scenario over the whole log, the longest-lived vehicle as the ego: for replaying a recording
    as it is (fidelity checks, benchmarks), not for evaluating planners."""
    vehicles = log[log["kind"].isin(VEHICLE_KINDS)]
    if vehicles.empty:
        raise DataError(f"log of recording {recording_id}", "kind", "at least one vehicle")
    ego_id = str(vehicles.groupby("agent_id")["frame"].count().idxmax())
    track = vehicles[vehicles["agent_id"] == ego_id].sort_values("t")
    lanes = match_lanes(roadmap, track[["x", "y"]].to_numpy(dtype=float), track["heading"].to_numpy(dtype=float))
    end = track.iloc[-1]
    start_s = float(track["t"].iloc[0]) + history_s
    return Scenario(f"{recording_id}/{ego_id}@replay", recording_id, ego_id, round(start_s, 6),
                    round(float(end["t"]), 6), history_s, (float(end["x"]), float(end["y"])),
                    float(end["heading"]), lanes, split)
