"""Traffic modes, swapped by name: who drives the logged agents once the planner takes the ego."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sumo_scenarios.log import VEHICLE_KINDS
from sumo_scenarios.route import match_lanes
from sumo_scenarios.tracks import Tracks


@dataclass(frozen=True)
class TrafficMode:
    """``replay``: every agent follows its log. ``reactive``: logged vehicles are handed to SUMO's
    drivers (IDM by default) at their logged state; pedestrians and bicycles stay replayed."""

    name: str
    sumo_driven_kinds: frozenset[str]

    def drives(self, kind: str) -> bool:
        return kind in self.sumo_driven_kinds


TRAFFIC_MODES = {
    "replay": TrafficMode("replay", frozenset()),
    "reactive": TrafficMode("reactive", frozenset(VEHICLE_KINDS)),
}


def traffic_mode(name: str) -> TrafficMode:
    try:
        return TRAFFIC_MODES[name]
    except KeyError:
        raise ValueError(f"unknown traffic mode {name!r}; known: {', '.join(TRAFFIC_MODES)}") from None


def route_edges(roadmap, tracks: Tracks, agent: int) -> tuple[str, ...]:
    """The normal edges of an agent's map-matched logged path (empty when it does not match)."""
    valid = tracks.valid[agent]
    states = tracks.states[agent, valid]
    if len(states) < 2:
        return ()
    lanes = match_lanes(roadmap, states[:, :2], states[:, 2])
    edges = [roadmap.lanes[lane].edge_id for lane in lanes if not roadmap.lanes[lane].internal]
    return tuple(dict.fromkeys(edges))


def nearest_edge(roadmap, kind: str, xy: np.ndarray) -> str:
    """An edge near ``xy`` for a ghost's placeholder route (any edge when none is near)."""
    for radius in (5.0, 50.0, 1e6):
        lanes = [lane for lane in roadmap.lanes_near(float(xy[0]), float(xy[1]), radius) if not lane.internal]
        if lanes:
            return lanes[0].edge_id
    raise ValueError(f"{roadmap.net_path}: the net has no drivable lane for a ghost {kind}")
