"""Hand-built road maps and scenes for the learned planner's tests (no SUMO needed).

The road: edge ``E0`` along +x from x=0 to x=100 with two lanes (``E0_0`` at y=-1.6, ``E0_1`` at
y=+1.6, 3.2 m wide), continued straight by ``E1_0`` (x=100..200) and, from ``E0_0``, a branch
``B_0`` that turns right to run south along x=110. The drivable area is the union of the lanes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import shapely

from planner.scene import DT_S, Scene, StateHistory
from sumo_scenarios.roadmap import Lane, RoadMap
from sumo_scenarios.route import route_centerline

LANE_WIDTH_M = 3.2
SPEED_LIMIT_MPS = 13.9
EGO_SIZE = np.array([4.5, 1.8])


def _lane(lane_id: str, edge: str, index: int, shape, successors=(), function: str = "") -> Lane:
    return Lane(lane_id, edge, index, np.asarray(shape, dtype=float), LANE_WIDTH_M, SPEED_LIMIT_MPS,
                frozenset({"passenger"}) if function != "crossing" else frozenset({"pedestrian"}), function,
                tuple(successors))


def straight_roadmap() -> RoadMap:
    """The road described in the module docstring, with a crossing over E1 at x=150."""
    turn = [(100.0, -1.6)] + [(100.0 + 10.0 * np.sin(a), -11.6 + 10.0 * np.cos(a)) for a in np.linspace(0.2, np.pi / 2, 6)]
    lanes = [
        _lane("E0_0", "E0", 0, [(0.0, -1.6), (100.0, -1.6)], ("E1_0", "B_0")),
        _lane("E0_1", "E0", 1, [(0.0, 1.6), (100.0, 1.6)]),
        _lane("E1_0", "E1", 0, [(100.0, -1.6), (200.0, -1.6)]),
        _lane("B_0", "B", 0, turn + [(110.0, -80.0)]),
        _lane("X_c", ":X", 0, [(150.0, -5.0), (150.0, 5.0)], function="crossing"),
    ]
    by_id = {ln.id: ln for ln in lanes}
    drivable = [ln for ln in lanes if ln.drivable]
    area = shapely.union_all([ln.polygon() for ln in drivable])
    shapely.prepare(area)
    ids = tuple(ln.id for ln in drivable)
    tree = shapely.STRtree([shapely.LineString(ln.shape) for ln in drivable])
    return RoadMap(Path("handmade.net.xml"), by_id, {}, area, tuple(shapely.bounds(area).tolist()), tree, ids)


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
