"""When a ghost may be handed to SUMO's driver: release rules after nuPlan's IDM agents.

A vehicle is released only where SUMO can hold it as it is: at its exact logged pose, on a normal
lane of its route (never inside a junction, where netconvert's guessed priorities would replace what
the humans did), where the car-following model could still stop at its next junction without braking
harder than the vehicle's deceleration if it has to yield there (so that SUMO's junction logic has
room to act), with its box free of every other box (the ego's included),
and with a gap to its leader that the car-following model accepts without braking harder than the
vehicle's own deceleration. Otherwise it stays replayed and is tried again at the next step.
"""

from __future__ import annotations

from types import ModuleType

import numpy as np

from sumo_scenarios.geometry import boxes_overlap
from sumo_scenarios.roadmap import RoadMap

RELEASE_POSE_TOLERANCE_M = 0.1
"""SUMO's copy of the ghost must be this close to its logged pose to be released."""
LEADER_LOOKAHEAD_M = 100.0
"""How far ahead the leader is looked for."""


def release_blocker(api: ModuleType, roadmap: RoadMap, agent_id: str, log_state: np.ndarray,
                    sim_state: np.ndarray, box: np.ndarray, other_boxes: np.ndarray, dt_s: float) -> str | None:
    """Why the ghost ``agent_id`` cannot be released now, or None when it can.

    ``log_state`` and ``sim_state`` are its logged and simulated ``[x, y, heading, speed]``, ``box`` its
    logged box and ``other_boxes`` (n, 5) every other agent's box now (NaN rows are ignored).
    """
    if np.hypot(*(sim_state[:2] - log_state[:2])) > RELEASE_POSE_TOLERANCE_M:
        return "pose"
    vehicle = api.vehicle
    lane = roadmap.lanes.get(vehicle.getLaneID(agent_id))
    if lane is None or lane.internal:
        return "junction"
    speed = float(log_state[3])
    decel = vehicle.getDecel(agent_id)
    links = vehicle.getNextLinks(agent_id)
    if links and not links[0][2]:  # its next link has no priority: it may have to stop at the junction
        to_junction_m = lane.length_m - vehicle.getLanePosition(agent_id)
        if vehicle.getFollowSpeed(agent_id, speed, to_junction_m, 0.0, decel) < speed - decel * dt_s - 1e-6:
            return "junction ahead"
    if boxes_overlap(box[None], other_boxes).any():
        return "occupied"
    leader = vehicle.getLeader(agent_id, LEADER_LOOKAHEAD_M)
    if leader and leader[0]:
        leader_id, gap_m = leader
        if gap_m < 0.0:  # closer than the model's minimum gap
            return "gap"
        follow = vehicle.getFollowSpeed(agent_id, speed, gap_m, vehicle.getSpeed(leader_id),
                                        vehicle.getDecel(leader_id), leader_id)
        if follow < speed - decel * dt_s - 1e-6:
            return "gap"
    return None
