"""Routes: the lanes of a logged path (map matching) and their centre line as one polyline."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import shapely

from sumo_scenarios.geometry import wrap_angle
from sumo_scenarios.roadmap import RoadMap

MATCH_RADIUS_M = 4.0
MATCH_HEADING_WEIGHT_M_PER_RAD = 4.0
"""Lateral metres that one radian of heading mismatch costs in map matching."""
MATCH_MAX_HEADING_RAD = np.pi / 2
"""A lane that runs more than this against the path's heading is never a match (wrong-way driving)."""
MATCH_SAMPLE_SPACING_M = 2.0
MAX_SKIPPED_LANES = 3
"""How many lanes a matched path may jump over between two samples (short internal lanes)."""
SUCCESSOR_COST_M = 0.1
LANE_CHANGE_COST_M = 1.0
"""What a transition costs in map matching, in metres of lateral error: lane changes only when they fit."""
LANE_CHANGE_LENGTH_M = 20.0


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
        # Of two equal points (where lanes join) keep the later one: it carries the next lane's speed limit.
        keep = np.concatenate([np.linalg.norm(np.diff(xy, axis=0), axis=1) > 1e-6, [True]])
        xy, speed = xy[keep], speed[keep]
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
        return Polyline(xy, s, speed)

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])

    @functools.cached_property
    def line(self) -> shapely.LineString:
        """The polyline as a shapely line, built once (planners project onto their route every step)."""
        return shapely.LineString(self.xy)

    def project(self, xy) -> np.ndarray:
        """Arc length (m) of the nearest point of the polyline to each point (..., 2)."""
        pts = np.asarray(xy, dtype=float)
        return shapely.line_locate_point(self.line, shapely.points(pts.reshape(-1, 2))).reshape(pts.shape[:-1])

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


def _lane_cost(roadmap: RoadMap, lane_id: str, x: float, y: float, heading: float) -> float | None:
    """Lateral distance plus heading mismatch; None for a lane that runs the other way."""
    lane = roadmap.lanes[lane_id]
    line = shapely.LineString(lane.shape)
    p = shapely.Point(x, y)
    dist = line.distance(p)
    s = line.project(p)
    s0, s1 = max(s - 0.5, 0.0), min(s + 0.5, line.length)
    a, b = line.interpolate(s0), line.interpolate(s1)
    lane_heading = np.arctan2(b.y - a.y, b.x - a.x)
    mismatch = abs(float(wrap_angle(heading - lane_heading)))
    if mismatch > MATCH_MAX_HEADING_RAD:
        return None
    return dist + MATCH_HEADING_WEIGHT_M_PER_RAD * mismatch


def _neighbours(roadmap: RoadMap, lane_id: str) -> list[str]:
    """The lanes left and right of a lane on the same edge (a lane change)."""
    lane = roadmap.lanes[lane_id]
    out = []
    for d in (-1, 1):
        other = roadmap.lanes.get(f"{lane.edge_id}_{lane.index + d}")
        if other is not None and other.edge_id == lane.edge_id and other.drivable:
            out.append(other.id)
    return out


def _reachable(roadmap: RoadMap, start: str, max_hops: int) -> dict[str, tuple[float, list[str]]]:
    """Lanes reachable from ``start`` in at most ``max_hops`` steps along successors or lane changes,
    each with the cheapest (cost, lane path) to it."""
    best = {start: (0.0, [start])}
    frontier = [start]
    for _ in range(max_hops):
        nxt = []
        for lid in frontier:
            cost, path = best[lid]
            steps = [(succ, SUCCESSOR_COST_M) for succ in roadmap.lanes[lid].successors if succ in roadmap.lanes]
            steps += [(nb, LANE_CHANGE_COST_M) for nb in _neighbours(roadmap, lid)]
            for other, step_cost in steps:
                if other not in best or cost + step_cost < best[other][0]:
                    best[other] = (cost + step_cost, path + [other])
                    nxt.append(other)
        frontier = nxt
    return best


def match_lanes(roadmap: RoadMap, xy: np.ndarray, heading_rad: np.ndarray) -> tuple[str, ...]:
    """The connected lane sequence that best explains a path (P, 2) with headings (P,).

    A Viterbi search over the drivable lanes near each resampled point, with transitions along the
    lane graph (successors, and lane changes to a neighbouring lane of the same edge) only. Lanes that
    run against the path's heading, and points with no lane within MATCH_RADIUS_M, are skipped.
    Returns an empty tuple when no connected sequence is found.
    """
    xy = np.asarray(xy, dtype=float)
    heading_rad = np.asarray(heading_rad, dtype=float)
    pts, hds = _resample_path(xy, heading_rad, MATCH_SAMPLE_SPACING_M)
    layers: list[dict[str, float]] = []
    for (x, y), h in zip(pts, hds, strict=True):
        costs = {lane.id: _lane_cost(roadmap, lane.id, x, y, h) for lane in roadmap.lanes_near(x, y, MATCH_RADIUS_M)}
        costs = {lid: c for lid, c in costs.items() if c is not None}
        if costs:  # points off the map (a track that starts before the net does) are skipped
            layers.append(costs)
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
                hop_cost, hops = reach[lid]
                total = pcost + c + hop_cost
                if lid not in new or total < new[lid][0]:
                    new[lid] = (total, ppath + hops[1:])
        if not new:
            return ()
        best = new
    _, path = min(best.values(), key=lambda v: v[0])
    return tuple(path)


def route_centerline(roadmap: RoadMap, lane_ids: tuple[str, ...] | list[str]) -> Polyline:
    """The centre line of a lane sequence as one polyline, with each lane's speed limit.

    A lane change (two consecutive lanes of one edge) is drawn as a straight move from the first lane to
    the second over LANE_CHANGE_LENGTH_M around the middle of what is left of the edge.
    """
    if not lane_ids:
        raise ValueError("route_centerline needs at least one lane")
    lanes = [roadmap.lanes[lid] for lid in lane_ids]
    lengths = [Polyline.from_points(lane.shape).length_m for lane in lanes]
    spans = [[0.0, length] for length in lengths]  # the part of each lane the route uses (arc length)
    for i in range(1, len(lanes)):
        if lanes[i].edge_id == lanes[i - 1].edge_id:
            lo, hi = spans[i - 1][0], lengths[i - 1]
            half = min(LANE_CHANGE_LENGTH_M, (hi - lo) / 2.0) / 2.0
            mid = (lo + hi) / 2.0
            spans[i - 1][1] = mid - half
            spans[i][0] = min(mid + half, lengths[i])
    xs, speeds = [], []
    for lane, (lo, hi) in zip(lanes, spans, strict=True):
        line = Polyline.from_points(lane.shape)
        inner = line.xy[(line.s_m > lo) & (line.s_m < hi)]
        part = np.concatenate([line.interpolate(np.array([lo])), inner, line.interpolate(np.array([hi]))])
        xs.append(part)
        speeds.append(np.full(len(part), lane.speed_limit_mps))
    return Polyline.from_points(np.concatenate(xs), np.concatenate(speeds))
