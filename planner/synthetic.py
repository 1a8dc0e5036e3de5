"""Scenes built by hand on the code-built roads of ``sumo_scenarios.handmade``: situations whose
right answer is obvious, for tests and for ``conplan diagnose``."""

from __future__ import annotations

import numpy as np

from planner.scene import DT_S, Scene, StateHistory
from sumo_scenarios.roadmap import RoadMap
from sumo_scenarios.route import route_centerline

EGO_SIZE = np.array([4.5, 1.8])


def constant_history(x: float, y: float, heading: float, speed: float, steps: int = 11) -> np.ndarray:
    """States (steps, 4) of a car that drove at constant speed and heading to (x, y) now."""
    back = speed * DT_S * np.arange(steps - 1, -1, -1)
    return np.stack([x - back * np.cos(heading), y - back * np.sin(heading),
                     np.full(steps, heading), np.full(steps, speed)], axis=1)


def make_scene(roadmap: RoadMap, ego=(20.0, -1.6, 0.0, 10.0), agents=(), route=("E0_0", "E1_0"),
               ego_id: str = "ego") -> Scene:
    """A scene at t=0: ``ego`` and ``agents`` ``(id, kind, x, y, heading, speed)`` with constant
    histories; agents are cars 4.5 x 1.8 m."""
    ego_states = constant_history(*ego)
    h = len(ego_states)
    ids = tuple(a[0] for a in agents)
    states = np.array([constant_history(*a[2:]) for a in agents]).reshape(len(agents), h, 4)
    hist = StateHistory(ids, tuple(a[1] for a in agents), states, np.tile(EGO_SIZE, (len(agents), 1)),
                        np.ones((len(agents), h), dtype=bool))
    return Scene(time_s=0.0, dt_s=DT_S, scenario_id="handmade", ego_id=ego_id, ego_states=ego_states,
                 ego_valid=np.ones(h, dtype=bool), ego_size=EGO_SIZE.copy(), agents=hist, roadmap=roadmap,
                 route_lanes=tuple(route), route=route_centerline(roadmap, route),
                 goal_xy=np.array([200.0, -1.6]))
