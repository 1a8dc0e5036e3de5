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


def busy_scene(roadmap: RoadMap, n_agents: int = 24, seed: int = 0,
               route: tuple[str, ...] = ("Win_1", ":J_WE1", "Eout_1")) -> Scene:
    """On ``sumo_scenarios.handmade.intersection_roadmap``: the ego approaching the junction from W
    at 10 m/s, 25 m into its arm, and ``n_agents`` cars on the other normal lanes (seeded positions
    and speeds, constant histories)."""
    rng = np.random.default_rng(seed)
    h = 11

    def history(lane_id: str, s_now: float, speed: float) -> np.ndarray:
        p0, p1 = roadmap.lanes[lane_id].shape[[0, -1]]
        d = (p1 - p0) / np.linalg.norm(p1 - p0)
        x, y = p0 + s_now * d
        return constant_history(x, y, float(np.arctan2(d[1], d[0])), speed, h)

    normal = [ln.id for ln in roadmap.lanes.values() if ln.function == "" and ln.id != "Win_1"]
    states = [history(normal[i % len(normal)], rng.uniform(5.0, 50.0), rng.uniform(0.0, 12.0)) for i in range(n_agents)]
    ego = history("Win_1", 125.0, 10.0)
    agents = StateHistory(tuple(f"a{i}" for i in range(n_agents)), ("car",) * n_agents,
                          np.array(states).reshape(n_agents, h, 4), np.tile(EGO_SIZE, (n_agents, 1)),
                          np.ones((n_agents, h), dtype=bool))
    return Scene(0.0, DT_S, "busy", "ego", ego, np.ones(h, dtype=bool), EGO_SIZE.copy(), agents, roadmap,
                 route, route_centerline(roadmap, route), roadmap.lanes[route[-1]].shape[-1].copy())
