"""The agents as SUMO vehicles: ghosts moved every step, and vehicles released to SUMO's drivers.

Every agent enters SUMO as a ghost at its logged pose (all checks off, moved with moveToXY). A ghost
with a route (the ego, and the vehicles SUMO's drivers will take over) is held on it: exact pose on
its route's edges (keepRoute 2 keeps a route whose edge the vehicle is on), mapped onto its route's
junction lane inside a junction (keepRoute 1), so that SUMO's junction logic sees where it is going.
A released vehicle's speed and lane-change modes go back to SUMO's defaults and SUMO drives it along
its route at its own desired speed. States are read back through one subscription per vehicle that
may be released (a ghost that stays one is where it was put; reading back 200 replayed ghosts every
step was a fifth of the bridge's cost on the I-80 replay), presence for every vehicle.
"""

from __future__ import annotations

from types import ModuleType

import numpy as np

from sumo_scenarios.sumo_frame import (
    centre_to_front,
    front_to_centre,
    heading_to_sumo_angle,
    sumo_angle_to_heading,
)

GHOST_SPEED_MODE = 32  # every safety check off (bit 5 is inverted in SUMO's speed mode)
GHOST_LANE_CHANGE_MODE = 0
DRIVER_SPEED_MODE = 31  # SUMO's default
DRIVER_LANE_CHANGE_MODE = 1621  # SUMO's default
KEEP_ROUTE_ANYWHERE = 2  # exact position, off-road allowed, route replaced unless the mapped edge is on it
KEEP_ROUTE_ON_ROUTE = 1  # position mapped onto the vehicle's own route (inside junctions)
IGNORE_PERMISSIONS = 4  # added for kinds whose lanes SUMO would not allow (pedestrians, bicycles)

VCLASS = {
    "car": "passenger",
    "truck": "truck",
    "bus": "bus",
    "motorcycle": "motorcycle",
    "bicycle": "bicycle",
    "pedestrian": "pedestrian",
}
_BASE_TYPE = {"bicycle": "DEFAULT_BIKETYPE"}
EGO_TYPE = "conplan_ego"
"""The ego's vType (a copy of its kind's, in red): SUMO names each vehicle's own copy of it
``conplan_ego@<ego id>`` in the FCD, since setLength gives every vehicle its own type."""
EGO_COLOUR = (220, 30, 30, 255)


class Actors:
    """The SUMO side of every agent: creation, moves, release to SUMO, and state read-back."""

    def __init__(self, api: ModuleType):
        self.api = api
        self._types: set[str] = set()
        self.length_m: dict[str, float] = {}
        self.extra_keep: dict[str, int] = {}  # moveToXY flags beyond the mode's: ignore lane permissions
        self.released: set[str] = set()
        self.read_back: set[str] = set()
        self._route_count = 0
        from_c = api.constants
        self._vars = (from_c.VAR_POSITION, from_c.VAR_ANGLE, from_c.VAR_SPEED)

    def _type_for(self, kind: str, ego: bool = False) -> str:
        type_id = EGO_TYPE if ego else f"conplan_{kind}"
        if type_id not in self._types:
            self.api.vehicletype.copy(_BASE_TYPE.get(kind, "DEFAULT_VEHTYPE"), type_id)
            self.api.vehicletype.setVehicleClass(type_id, VCLASS[kind])
            if ego:
                self.api.vehicletype.setColor(type_id, EGO_COLOUR)
            self._types.add(type_id)
        return type_id

    def add(self, agent_id: str, kind: str, length_m: float, width_m: float, speed_mps: float,
            route_edges: list[str], max_speed_mps: float, ego: bool = False, read_back: bool = True) -> None:
        """Create an agent as a ghost on ``route_edges`` (its matched route, or any edge for a ghost);
        the ego gets the vType EGO_TYPE, so that SUMO's outputs (FCD) and its GUI mark it. With
        ``read_back``, ``read`` reports its state (an agent that SUMO may drive must be read back).

        ``max_speed_mps`` is the fastest it will go: SUMO's drivers accept gaps at junctions by how
        fast a foe could arrive, which for a ghost left at the vehicle type's 55 m/s is far too soon.
        """
        api = self.api
        route_id = f"conplan_r{self._route_count}"
        self._route_count += 1
        api.route.add(route_id, route_edges)
        api.vehicle.add(agent_id, route_id, self._type_for(kind, ego), depart="now", departLane="best",
                        departSpeed=f"{max(speed_mps, 0.0):.3f}")
        api.vehicle.setLength(agent_id, float(length_m))
        api.vehicle.setWidth(agent_id, float(width_m))
        self.set_max_speed(agent_id, max_speed_mps)
        api.vehicle.setSpeedMode(agent_id, GHOST_SPEED_MODE)
        api.vehicle.setLaneChangeMode(agent_id, GHOST_LANE_CHANGE_MODE)
        if read_back:
            api.vehicle.subscribe(agent_id, self._vars)
            self.read_back.add(agent_id)
        self.length_m[agent_id] = float(length_m)
        self.extra_keep[agent_id] = IGNORE_PERMISSIONS if kind in ("bicycle", "pedestrian") else 0

    def move(self, agent_ids: list[str], states: np.ndarray, on_route: np.ndarray | bool = False) -> None:
        """Put ghosts at box-centre states (n, 4) for the next step, with their speed; those ``on_route``
        (per ghost, or all) mapped onto their own route."""
        if not agent_ids:
            return
        lengths = np.array([self.length_m[a] for a in agent_ids])
        fx, fy = centre_to_front(states[:, 0], states[:, 1], states[:, 2], lengths)
        angles = heading_to_sumo_angle(states[:, 2])
        move_to, set_speed = self.api.vehicle.moveToXY, self.api.vehicle.setSpeed
        base = np.where(np.broadcast_to(on_route, (len(agent_ids),)), KEEP_ROUTE_ON_ROUTE, KEEP_ROUTE_ANYWHERE)
        keep = [int(b) | self.extra_keep[a] for a, b in zip(agent_ids, base, strict=True)]
        for agent_id, x, y, angle, speed, k in zip(agent_ids, fx.tolist(), fy.tolist(), angles.tolist(),
                                                   states[:, 3].tolist(), keep, strict=True):
            move_to(agent_id, "", 0, x, y, angle, k)
            set_speed(agent_id, speed)

    def set_max_speed(self, agent_id: str, max_speed_mps: float) -> None:
        """Tell SUMO how fast a ghost may go (at least 0.1 m/s: SUMO needs a positive maximum)."""
        self.api.vehicle.setMaxSpeed(agent_id, max(float(max_speed_mps), 0.1))

    def restore_route(self, agent_id: str, route_edges: tuple[str, ...]) -> bool:
        """Give a ghost back its route from the edge it is on (after a detour replaced it); False when
        that edge is not on the route."""
        edge = self.api.vehicle.getRoadID(agent_id)
        if edge not in route_edges:
            return False
        self.api.vehicle.setRoute(agent_id, list(route_edges[route_edges.index(edge):]))
        return True

    def release(self, agent_id: str, speed_mps: float, desired_speed_mps: float, speed_factor: float,
                vtype: str | None = None) -> None:
        """Hand a ghost to SUMO's driver model, keeping its current speed; it then drives at most at
        ``desired_speed_mps``, and at ``speed_factor`` times a lane's limit (fixed: no random factor).
        With ``vtype`` (the user's vType it was recorded with, loaded from the recording's additional
        file) it drives as that type: its car-following model and parameters, its size."""
        vehicle = self.api.vehicle
        if vtype is not None:
            vehicle.setType(agent_id, vtype)
        self.set_max_speed(agent_id, desired_speed_mps)
        vehicle.setSpeedFactor(agent_id, float(speed_factor))
        vehicle.setSpeedMode(agent_id, DRIVER_SPEED_MODE)
        vehicle.setLaneChangeMode(agent_id, DRIVER_LANE_CHANGE_MODE)
        vehicle.setSpeed(agent_id, -1.0)
        vehicle.setPreviousSpeed(agent_id, float(speed_mps))
        self.released.add(agent_id)

    def remove(self, agent_id: str) -> None:
        if agent_id in self.api.vehicle.getIDList():
            if agent_id in self.read_back:
                self.api.vehicle.unsubscribe(agent_id)  # a subscription to a removed vehicle fails the next step
            self.api.vehicle.remove(agent_id)
        self.read_back.discard(agent_id)
        self.length_m.pop(agent_id, None)
        self.extra_keep.pop(agent_id, None)
        self.released.discard(agent_id)

    def read(self) -> tuple[list[str], np.ndarray]:
        """The ids of every agent SUMO has now and their box-centre states (n, 4) ``[x, y, heading,
        speed]``: NaN for the agents added without ``read_back``."""
        ids = [a for a in self.api.vehicle.getIDList() if a in self.length_m]
        states = np.full((len(ids), 4), np.nan)
        results = self.api.vehicle.getAllSubscriptionResults()
        rows = [i for i, a in enumerate(ids) if a in results]
        if not rows:
            return ids, states
        pos_k, ang_k, spd_k = self._vars
        raw = np.array([(*results[ids[i]][pos_k], results[ids[i]][ang_k], results[ids[i]][spd_k]) for i in rows])
        heading = sumo_angle_to_heading(raw[:, 2])
        lengths = np.array([self.length_m[ids[i]] for i in rows])
        cx, cy = front_to_centre(raw[:, 0], raw[:, 1], heading, lengths)
        states[rows] = np.column_stack([cx, cy, heading, raw[:, 3]])
        return ids, states
