"""Traffic modes, swapped by name, and the routes SUMO's drivers follow once they take a vehicle over.

A route is a sequence of normal edges (SUMO's routes hold no junction lanes): the edges of the
vehicle's whole logged track, map-matched, with the edges before and after any junction lane the
track starts or ends on, extended along the lane graph ``ROUTE_EXTENSION_M`` past the log (as nuPlan
extends its agents' routes), so that SUMO removes a vehicle only where the net truly ends.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import shapely

from sumo_scenarios.log import VEHICLE_KINDS
from sumo_scenarios.roadmap import RoadMap
from sumo_scenarios.route import match_lanes
from sumo_scenarios.sumo_frame import centre_to_front

ROUTE_EXTENSION_M = 300.0
"""How far past the end of its log a vehicle's route goes on along the lane graph (straightest successor)."""
ON_ROUTE_MARGIN_M = 0.5
"""A front bumper up to this far outside a route lane's edges is still on that lane."""
PARKED_SPEED_MPS = 0.5
"""A vehicle never faster than this over its whole log is parked: it stays replayed."""


@dataclass(frozen=True)
class TrafficMode:
    """Who drives the logged vehicles once the planner takes the ego.

    ``replay``: every agent follows its log. ``reactive``: logged vehicles are handed to SUMO's drivers
    as soon as the release rules allow (bridge/episode.py). ``hybrid``: a vehicle follows its log until
    the ego comes within ``conflict_distance_m`` of it (or its log in the next ``conflict_horizon_s``
    would overlap the ego's actual box), then it is released under the same rules. Pedestrians and
    bicycles stay replayed in every mode.
    """

    name: str
    sumo_driven_kinds: frozenset[str]
    conflict_distance_m: float | None = None
    conflict_horizon_s: float = 1.0

    def drives(self, kind: str) -> bool:
        return kind in self.sumo_driven_kinds


HYBRID_CONFLICT_DISTANCE_M = 20.0
"""The hybrid mode releases a vehicle whose box comes this close to the ego's (centre distance minus
both half lengths)."""

TRAFFIC_MODES = {
    "replay": TrafficMode("replay", frozenset()),
    "reactive": TrafficMode("reactive", frozenset(VEHICLE_KINDS)),
    "hybrid": TrafficMode("hybrid", frozenset(VEHICLE_KINDS), conflict_distance_m=HYBRID_CONFLICT_DISTANCE_M),
}


def traffic_mode(name: str) -> TrafficMode:
    try:
        return TRAFFIC_MODES[name]
    except KeyError:
        raise ValueError(f"unknown traffic mode {name!r}; known: {', '.join(TRAFFIC_MODES)}") from None


@dataclass(frozen=True)
class Route:
    """A SUMO route (normal edges) and the lanes that lie on it: every lane of its edges (``edge_lanes``)
    and the junction lanes that connect one of its edges to the next (``junction_lanes``);
    ``ends_net`` when it ends where the net does (no road goes on from its last edge)."""

    roadmap: RoadMap = field(repr=False)
    edges: tuple[str, ...]
    edge_lanes: frozenset[str]
    junction_lanes: frozenset[str]
    ends_net: bool = False

    @functools.cached_property
    def areas(self) -> tuple[shapely.Geometry, shapely.Geometry]:
        """The route's edge lanes and junction lanes as prepared areas, each lane widened by
        ON_ROUTE_MARGIN_M (built on first use: only the ghosts held on their route need them)."""
        out = []
        for lanes in (self.edge_lanes, self.junction_lanes):
            polygons = [self.roadmap.lanes[lane].polygon() for lane in sorted(lanes)]
            area = shapely.buffer(shapely.union_all(polygons), ON_ROUTE_MARGIN_M) if polygons else shapely.Polygon()
            shapely.prepare(area)
            out.append(area)
        return out[0], out[1]


@functools.lru_cache(maxsize=16)
def _junction_ends(roadmap: RoadMap) -> dict[str, tuple[str, str]]:
    """For each junction lane, the normal edges it leads from and to (through chains of junction lanes)."""
    into: dict[str, str] = {}
    for lane in roadmap.lanes.values():
        for succ in lane.successors:
            if succ in roadmap.lanes and roadmap.lanes[succ].internal:
                into.setdefault(succ, lane.id)

    def walk(lane_id: str, step) -> str | None:
        seen = set()
        while lane_id in roadmap.lanes and roadmap.lanes[lane_id].internal and lane_id not in seen:
            seen.add(lane_id)
            lane_id = step(lane_id)
            if lane_id is None:
                return None
        lane = roadmap.lanes.get(lane_id)
        return None if lane is None or lane.internal else lane.edge_id

    def forward(lane_id: str) -> str | None:
        succ = roadmap.lanes[lane_id].successors
        return succ[0] if succ else None

    out = {}
    for lane_id in into:
        a, b = walk(lane_id, into.get), walk(lane_id, forward)
        if a is not None and b is not None:
            out[lane_id] = (a, b)
    return out


def _straightest(roadmap: RoadMap, lane_id: str) -> str | None:
    """The successor of a lane that turns least (the next lane of the road ahead), or None."""
    lane = roadmap.lanes[lane_id]
    succ = [s for s in lane.successors if s in roadmap.lanes and roadmap.lanes[s].drivable]
    if not succ:
        return None
    d = lane.shape[-1] - lane.shape[-2]
    heading = np.arctan2(d[1], d[0])

    def turn(s: str) -> float:
        shape = roadmap.lanes[s].shape
        e = shape[-1] - shape[0]
        return abs(float(np.angle(np.exp(1j * (np.arctan2(e[1], e[0]) - heading)))))

    return min(succ, key=lambda s: (turn(s), s))


def route_from_lanes(roadmap: RoadMap, lanes: tuple[str, ...]) -> Route:
    """The route of a matched lane sequence: its normal edges, the edge before a junction lane it starts
    on, and ROUTE_EXTENSION_M more along the lane graph past its last lane (empty for no lanes)."""
    if not lanes:
        return Route(roadmap, (), frozenset(), frozenset())
    ends = _junction_ends(roadmap)
    edges = [roadmap.lanes[lane].edge_id for lane in lanes if not roadmap.lanes[lane].internal]
    if roadmap.lanes[lanes[0]].internal and lanes[0] in ends:
        edges.insert(0, ends[lanes[0]][0])
    lane_id, ahead, ends_net = lanes[-1], 0.0, False
    seen = set(edges)
    while ahead < ROUTE_EXTENSION_M:
        lane_id = _straightest(roadmap, lane_id)
        if lane_id is None:
            ends_net = True
            break
        lane = roadmap.lanes[lane_id]
        ahead += lane.length_m
        if not lane.internal:
            if lane.edge_id in seen:  # a loop: the road ahead is already on the route
                break
            edges.append(lane.edge_id)
            seen.add(lane.edge_id)
    edges = list(dict.fromkeys(edges))
    pairs = set(zip(edges, edges[1:], strict=False))
    edge_set = set(edges)
    edge_lanes = frozenset(lane.id for lane in roadmap.lanes.values() if not lane.internal and lane.edge_id in edge_set)
    junction_lanes = frozenset(lane for lane, pair in ends.items() if pair in pairs)
    return Route(roadmap, tuple(edges), edge_lanes, junction_lanes, ends_net)


_ROUTES: dict[tuple[str, int, str, float], Route] = {}


def vehicle_route(recording, agent_id: str, dt_s: float) -> Route:
    """The route of a logged vehicle from its whole track in the recording (empty when it does not
    map-match), cached per log file version and vehicle: every episode of the recording uses it."""
    log_path = recording.root / "log.parquet"
    key = (str(log_path), log_path.stat().st_mtime_ns, agent_id, dt_s)
    if key not in _ROUTES:
        tracks = recording.tracks(dt_s)
        a = tracks.index(agent_id)
        states = tracks.states[a, tracks.valid[a]]
        lanes = match_lanes(recording.roadmap, states[:, :2], states[:, 2]) if len(states) >= 2 else ()
        _ROUTES[key] = route_from_lanes(recording.roadmap, lanes)
    return _ROUTES[key]


def desired_speeds_mps(recording, agent_ids, dt_s: float) -> np.ndarray:
    """Each vehicle's own desired speed: the highest speed of its whole logged track (one per id)."""
    tracks = recording.tracks(dt_s)
    top = np.where(tracks.valid, tracks.states[..., 3], -np.inf).max(axis=1)
    row = {agent_id: a for a, agent_id in enumerate(tracks.ids)}
    return top[[row[agent_id] for agent_id in agent_ids]]


def placement(route: Route, state: np.ndarray, length_m: float) -> str:
    """Where a vehicle at box-centre ``state`` is with respect to its route, judged at its front bumper
    (the point SUMO maps): "edge" (on a lane of a route edge), "junction" (on a junction lane between
    two route edges) or "off"; "on" with a margin of ON_ROUTE_MARGIN_M."""
    fx, fy = centre_to_front(state[0], state[1], state[2], length_m)
    edge_area, junction_area = route.areas
    if shapely.contains_xy(edge_area, fx, fy):
        return "edge"
    if shapely.contains_xy(junction_area, fx, fy):
        return "junction"
    return "off"


def nearest_edges(roadmap, xy: np.ndarray) -> list[str]:
    """An edge near each point (m, 2) for a ghost's placeholder route: the first normal lane's within
    5 m, else within 50 m, else any."""
    edges: list[str | None] = [None] * len(xy)
    for radius in (5.0, 50.0, 1e6):
        todo = [i for i, e in enumerate(edges) if e is None]
        if not todo:
            break
        for i, lanes in zip(todo, roadmap.lanes_near_points(xy[todo], radius), strict=True):
            edges[i] = next((lane.edge_id for lane in lanes if not lane.internal), None)
    if None in edges:
        raise ValueError(f"{roadmap.net_path}: the net has no drivable lane for a ghost")
    return edges
