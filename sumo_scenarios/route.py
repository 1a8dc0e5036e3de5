"""Routes: the lanes of a logged path (map matching) and their centre line as one polyline."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely

from sumo_scenarios.geometry import wrap_angle
from sumo_scenarios.roadmap import RoadMap

MATCH_RADIUS_M = 4.0
MATCH_HEADING_WEIGHT_M_PER_RAD = 4.0
"""Lateral metres that one radian of heading mismatch costs in map matching."""
MATCH_SAMPLE_SPACING_M = 2.0
MAX_SKIPPED_LANES = 3
"""How many lanes a matched path may jump over between two samples (short internal lanes)."""


@dataclass(frozen=True)
class Polyline:
    """A polyline (P, 2) with its cumulative arc length (P,) and per-point speed limit (P,)."""

    xy: np.ndarray = field(repr=False)
    s_m: np.ndarray = field(repr=False)
    speed_limit_mps: np.ndarray = field(repr=False)

    @staticmethod
    def from_points(xy: np.ndarray, speed_limit_mps: np.ndarray | float = np.inf) -> Polyline:
        xy = np.asarray(xy, dtype=float)
        speed = np.broadcast_to(np.asarray(speed_limit_mps, dtype=float), (len(xy),)).copy()
        keep = np.concatenate([[True], np.linalg.norm(np.diff(xy, axis=0), axis=1) > 1e-6])
        xy, speed = xy[keep], speed[keep]
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
        return Polyline(xy, s, speed)

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])

    def project(self, xy) -> np.ndarray:
        """Arc length (m) of the nearest point of the polyline to each point (..., 2)."""
        pts = np.asarray(xy, dtype=float)
        line = shapely.LineString(self.xy)
        return shapely.line_locate_point(line, shapely.points(pts.reshape(-1, 2))).reshape(pts.shape[:-1])

    def interpolate(self, s_m) -> np.ndarray:
        """Points (..., 2) at arc lengths ``s_m``; beyond the ends the end segments are extended."""
        s = np.asarray(s_m, dtype=float)
        x = _interp_extrapolate(s, self.s_m, self.xy[:, 0])
        y = _interp_extrapolate(s, self.s_m, self.xy[:, 1])
        return np.stack([x, y], axis=-1)

    def heading(self, s_m) -> np.ndarray:
        """Tangent heading (rad) at arc lengths ``s_m``."""
        seg = np.clip(np.searchsorted(self.s_m, np.asarray(s_m, dtype=float), side="right") - 1, 0, len(self.s_m) - 2)
        d = self.xy[seg + 1] - self.xy[seg]
        return np.arctan2(d[..., 1], d[..., 0])

    def speed_limit(self, s_m) -> np.ndarray:
        idx = np.clip(np.searchsorted(self.s_m, np.asarray(s_m, dtype=float), side="right") - 1, 0, len(self.s_m) - 1)
        return self.speed_limit_mps[idx]


def _interp_extrapolate(s, sp, vp):
    if len(sp) < 2:
        return np.full_like(s, vp[0])
    out = np.interp(s, sp, vp)
    lo = s < sp[0]
    hi = s > sp[-1]
    out = np.where(lo, vp[0] + (s - sp[0]) * (vp[1] - vp[0]) / (sp[1] - sp[0]), out)
    out = np.where(hi, vp[-1] + (s - sp[-1]) * (vp[-1] - vp[-2]) / (sp[-1] - sp[-2]), out)
    return out


def _resample_path(xy: np.ndarray, heading: np.ndarray, spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
    d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    if d[-1] < spacing_m:
        return xy[[0, -1]], heading[[0, -1]]
    targets = np.arange(0.0, d[-1] + 1e-9, spacing_m)
    idx = np.clip(np.searchsorted(d, targets), 0, len(xy) - 1)
    idx = np.unique(np.concatenate([idx, [len(xy) - 1]]))
    return xy[idx], heading[idx]


def _lane_cost(roadmap: RoadMap, lane_id: str, x: float, y: float, heading: float) -> float:
    lane = roadmap.lanes[lane_id]
    line = shapely.LineString(lane.shape)
    p = shapely.Point(x, y)
    dist = line.distance(p)
    s = line.project(p)
    s0, s1 = max(s - 0.5, 0.0), min(s + 0.5, line.length)
    a, b = line.interpolate(s0), line.interpolate(s1)
    lane_heading = np.arctan2(b.y - a.y, b.x - a.x)
    return dist + MATCH_HEADING_WEIGHT_M_PER_RAD * abs(float(wrap_angle(heading - lane_heading)))


def _reachable(roadmap: RoadMap, start: str, max_hops: int) -> dict[str, list[str]]:
    """Lanes reachable from ``start`` in at most ``max_hops`` successor steps, each with its path."""
    paths = {start: [start]}
    frontier = [start]
    for _ in range(max_hops):
        nxt = []
        for lid in frontier:
            for succ in roadmap.lanes[lid].successors:
                if succ in roadmap.lanes and succ not in paths:
                    paths[succ] = paths[lid] + [succ]
                    nxt.append(succ)
        frontier = nxt
    return paths


def match_lanes(roadmap: RoadMap, xy: np.ndarray, heading_rad: np.ndarray) -> tuple[str, ...]:
    """The connected lane sequence that best explains a path (P, 2) with headings (P,).

    A Viterbi search over the drivable lanes near each resampled point, with transitions along the
    lane graph only; points with no lane within MATCH_RADIUS_M are skipped. Returns an empty tuple
    when no connected sequence is found.
    """
    xy = np.asarray(xy, dtype=float)
    heading_rad = np.asarray(heading_rad, dtype=float)
    pts, hds = _resample_path(xy, heading_rad, MATCH_SAMPLE_SPACING_M)
    layers: list[dict[str, float]] = []
    for (x, y), h in zip(pts, hds, strict=True):
        near = roadmap.lanes_near(x, y, MATCH_RADIUS_M)
        if near:  # points off the map (a track that starts before the net does) are skipped
            layers.append({lane.id: _lane_cost(roadmap, lane.id, x, y, h) for lane in near})
    if not layers:
        return ()
    # best[lane] = (cost, lane path so far)
    best: dict[str, tuple[float, list[str]]] = {lid: (c, [lid]) for lid, c in layers[0].items()}
    for layer in layers[1:]:
        new: dict[str, tuple[float, list[str]]] = {}
        for prev, (pcost, ppath) in best.items():
            reach = _reachable(roadmap, prev, MAX_SKIPPED_LANES)
            for lid, c in layer.items():
                if lid not in reach:
                    continue
                hops = len(reach[lid]) - 1
                total = pcost + c + 0.1 * hops
                if lid not in new or total < new[lid][0]:
                    new[lid] = (total, ppath + reach[lid][1:])
        if not new:
            return ()
        best = new
    _, path = min(best.values(), key=lambda v: v[0])
    return tuple(path)


def route_centerline(roadmap: RoadMap, lane_ids: tuple[str, ...] | list[str]) -> Polyline:
    """The centre line of a lane sequence as one polyline, with each lane's speed limit."""
    xs, speeds = [], []
    for lid in lane_ids:
        lane = roadmap.lanes[lid]
        xs.append(lane.shape)
        speeds.append(np.full(len(lane.shape), lane.speed_limit_mps))
    if not xs:
        raise ValueError("route_centerline needs at least one lane")
    return Polyline.from_points(np.concatenate(xs), np.concatenate(speeds))
