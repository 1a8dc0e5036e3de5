"""How well a converted map fits its log: the measures every converter reports and stores.

- the share of logged vehicle positions (box centres) inside the drivable area;
- the share of vehicle tracks that map-match to a connected lane sequence;
- how many pairs of agents overlap in some frame of the log (a log should have few: replay would
  count each as a collision that the log "has");
- for maps converted from lanelet2, the share of lanelet centre-line points within
  ``AGREEMENT_RADIUS_M`` of a SUMO lane heading the same way.

A converter writes the report as ``quality.json`` in the recording directory.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import shapely

from sumo_scenarios.extract import overlapping_pairs
from sumo_scenarios.geometry import wrap_angle
from sumo_scenarios.log import VEHICLE_KINDS
from sumo_scenarios.roadmap import RoadMap
from sumo_scenarios.route import match_lanes

QUALITY_FILE = "quality.json"
AGREEMENT_RADIUS_M = 0.5
AGREEMENT_HEADING_RAD = np.radians(30.0)
"""A SUMO lane matches a lanelet point when its centre line passes within 0.5 m heading within 30
degrees: half a metre is well inside a lane, 30 degrees tells the two directions of a road apart."""
HEADING_PROBE_M = 0.5
"""A lane's heading at a point is taken over this distance either side of it."""


@dataclass(frozen=True)
class MapQuality:
    """Counts behind the shares, so that an empty log reads as 'nothing measured', not as 0 %."""

    vehicle_positions: int
    positions_inside: int
    vehicle_tracks: int
    tracks_matched: int
    overlapping_pairs: int
    vehicle_overlapping_pairs: int
    lanelet_agreement: float | None = None

    @property
    def inside_share(self) -> float:
        return self.positions_inside / self.vehicle_positions if self.vehicle_positions else float("nan")

    @property
    def matched_share(self) -> float:
        return self.tracks_matched / self.vehicle_tracks if self.vehicle_tracks else float("nan")

    def to_dict(self) -> dict:
        return {**asdict(self), "inside_share": self.inside_share, "matched_share": self.matched_share}

    def format(self) -> str:
        lines = [
            f"vehicle positions inside the drivable area: {self.inside_share:.1%} "
            f"({self.positions_inside} of {self.vehicle_positions})",
            f"vehicle tracks matched to a connected route: {self.matched_share:.1%} "
            f"({self.tracks_matched} of {self.vehicle_tracks})",
            f"agent pairs overlapping in some frame: {self.overlapping_pairs} "
            f"({self.vehicle_overlapping_pairs} between vehicles)",
        ]
        if self.lanelet_agreement is not None:
            lines.append(f"lanelet centre-line points on a SUMO lane: {self.lanelet_agreement:.1%}")
        return "\n".join(lines)


def map_quality(roadmap: RoadMap, log: pd.DataFrame, lanelet_agreement: float | None = None) -> MapQuality:
    """The quality measures of a validated log on its road map."""
    vehicles = log[log["kind"].isin(VEHICLE_KINDS)]
    xy = vehicles[["x", "y"]].to_numpy(dtype=float)
    inside = int(shapely.contains_xy(roadmap.drivable_area, xy[:, 0], xy[:, 1]).sum()) if len(xy) else 0
    matched = 0
    tracks = vehicles.groupby("agent_id", sort=True)
    for _, track in tracks:
        matched += _track_matches(roadmap, track.sort_values("frame"))
    pairs = overlapping_pairs(log).drop_duplicates(["agent_a", "agent_b"])
    kind_of = dict(zip(log["agent_id"], log["kind"], strict=True))
    both_vehicles = (pairs["agent_a"].map(kind_of).isin(VEHICLE_KINDS)
                     & pairs["agent_b"].map(kind_of).isin(VEHICLE_KINDS))
    return MapQuality(
        vehicle_positions=len(xy),
        positions_inside=inside,
        vehicle_tracks=tracks.ngroups,
        tracks_matched=matched,
        overlapping_pairs=len(pairs),
        vehicle_overlapping_pairs=int(both_vehicles.sum()),
        lanelet_agreement=lanelet_agreement,
    )


def _track_matches(roadmap: RoadMap, track: pd.DataFrame) -> bool:
    """Whether every gap-free piece of a track (sorted by frame) map-matches to a connected route."""
    frames = track["frame"].to_numpy()
    xy = track[["x", "y"]].to_numpy(dtype=float)
    heading = track["heading"].to_numpy(dtype=float)
    for idx in np.split(np.arange(len(frames)), np.flatnonzero(np.diff(frames) != 1) + 1):
        if not match_lanes(roadmap, xy[idx], heading[idx]):
            return False
    return True


def centreline_agreement(roadmap: RoadMap, centre_lines: list[np.ndarray]) -> float:
    """Share of the points of ``centre_lines`` ((P, 2) each, in driving order) that lie within
    ``AGREEMENT_RADIUS_M`` of a SUMO lane (normal or internal) heading within ``AGREEMENT_HEADING_RAD``."""
    lanes = [lane for lane in roadmap.lanes.values() if lane.function in ("", "internal")]
    lines = [shapely.LineString(lane.shape) for lane in lanes]
    tree = shapely.STRtree(lines)
    pts = np.concatenate(centre_lines)
    heading = np.concatenate([_point_headings(c) for c in centre_lines])
    point_idx, lane_idx = tree.query(shapely.points(pts), predicate="dwithin", distance=AGREEMENT_RADIUS_M)
    good = np.zeros(len(pts), dtype=bool)
    for p, k in zip(point_idx.tolist(), lane_idx.tolist(), strict=True):
        if not good[p]:
            good[p] = abs(float(wrap_angle(heading[p] - _lane_heading(lines[k], pts[p])))) <= AGREEMENT_HEADING_RAD
    return float(good.mean()) if len(pts) else float("nan")


def _point_headings(line: np.ndarray) -> np.ndarray:
    d = np.diff(line, axis=0)
    h = np.arctan2(d[:, 1], d[:, 0])
    return np.concatenate([h, h[-1:]])


def _lane_heading(line: shapely.LineString, point: np.ndarray) -> float:
    s = line.project(shapely.Point(point))
    a = line.interpolate(max(s - HEADING_PROBE_M, 0.0))
    b = line.interpolate(min(s + HEADING_PROBE_M, line.length))
    return float(np.arctan2(b.y - a.y, b.x - a.x))


def write_quality(quality: MapQuality, directory: str | Path) -> Path:
    """Write ``quality.json`` into a (staging) recording directory."""
    path = Path(directory) / QUALITY_FILE
    path.write_text(json.dumps(quality.to_dict(), indent=1))
    return path
