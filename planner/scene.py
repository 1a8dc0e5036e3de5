"""The planner's input at one instant, built by one function from a log or from SUMO state.

Training cuts scenes from a log (``history_from_log``); the bridge keeps a ``StateHistory`` of what
SUMO reports. Both go through ``build_scene``, so that a planner cannot tell them apart.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from sumo_scenarios.recording import Scenario
from sumo_scenarios.roadmap import RoadMap
from sumo_scenarios.route import Polyline, route_centerline
from sumo_scenarios.tracks import Tracks, tracks_from_log

DT_S = 0.1
HISTORY_S = 1.0
HORIZON_S = 3.0
SCENE_RADIUS_M = 60.0
MAX_AGENTS = 64

# Last axis of a state array.
SX, SY, SHEADING, SSPEED = range(4)


@dataclass(frozen=True)
class StateHistory:
    """States of many agents over the last H steps (oldest first; the last column is now).

    ``states`` (A, H, 4) holds ``[x_m, y_m, heading_rad, speed_mps]`` of the box centre; ``sizes``
    (A, 2) ``[length_m, width_m]``; ``valid`` (A, H) whether the agent existed at that step.
    """

    ids: tuple[str, ...]
    kinds: tuple[str, ...]
    states: np.ndarray = field(repr=False)
    sizes: np.ndarray = field(repr=False)
    valid: np.ndarray = field(repr=False)

    def __post_init__(self):
        a = len(self.ids)
        if self.states.shape[0] != a or self.states.shape[-1] != 4 or self.states.ndim != 3:
            raise ValueError(f"states must be ({a}, H, 4), got {self.states.shape}")
        if self.sizes.shape != (a, 2) or self.valid.shape != self.states.shape[:2] or len(self.kinds) != a:
            raise ValueError("ids, kinds, sizes and valid must agree with states")

    @property
    def steps(self) -> int:
        return self.states.shape[1]

    def index(self, agent_id: str) -> int:
        return self.ids.index(agent_id)

    def boxes_now(self) -> np.ndarray:
        """Current boxes (A, 5), NaN for agents not present now."""
        s = self.states[:, -1]
        boxes = np.concatenate([s[:, :3], self.sizes], axis=1)
        boxes[~self.valid[:, -1]] = np.nan
        return boxes

    def select(self, idx) -> StateHistory:
        idx = np.asarray(idx, dtype=int)
        return StateHistory(
            tuple(self.ids[i] for i in idx), tuple(self.kinds[i] for i in idx),
            self.states[idx], self.sizes[idx], self.valid[idx],
        )


@dataclass(frozen=True)
class Scene:
    """What a planner sees at ``time_s``: the ego, the agents around it, the map and the route.

    All coordinates are in the map frame. ``agents`` excludes the ego and holds at most
    ``MAX_AGENTS`` agents within ``SCENE_RADIUS_M``, nearest first.
    """

    time_s: float
    dt_s: float
    scenario_id: str
    ego_id: str
    ego_states: np.ndarray = field(repr=False)  # (H, 4)
    ego_valid: np.ndarray = field(repr=False)  # (H,)
    ego_size: np.ndarray = field(repr=False)  # (2,) length, width
    agents: StateHistory = field(repr=False)
    roadmap: RoadMap = field(repr=False)
    route_lanes: tuple[str, ...]
    route: Polyline = field(repr=False)
    goal_xy: np.ndarray = field(repr=False)  # (2,)

    @property
    def ego_now(self) -> np.ndarray:
        """The ego's current state ``[x, y, heading, speed]``."""
        return self.ego_states[-1]

    @property
    def ego_box(self) -> np.ndarray:
        return np.concatenate([self.ego_now[:3], self.ego_size])


@functools.lru_cache(maxsize=256)
def _route_polyline(roadmap: RoadMap, lanes: tuple[str, ...]) -> Polyline:
    return route_centerline(roadmap, lanes)


def build_scene(
    history: StateHistory,
    *,
    time_s: float,
    scenario: Scenario,
    roadmap: RoadMap,
    dt_s: float = DT_S,
    radius_m: float = SCENE_RADIUS_M,
    max_agents: int = MAX_AGENTS,
) -> Scene:
    """The scene of ``scenario``'s ego at ``time_s`` from a history that holds the ego and the agents."""
    e = history.index(scenario.ego_id)
    if not history.valid[e, -1]:
        raise ValueError(f"ego {scenario.ego_id!r} is not present at t={time_s:.2f} s")
    ego_xy = history.states[e, -1, :2]
    d = np.linalg.norm(history.states[:, -1, :2] - ego_xy, axis=1)
    d[~history.valid[:, -1]] = np.inf
    d[e] = np.inf
    near = np.flatnonzero(d <= radius_m)
    others = near[np.argsort(d[near], kind="stable")][:max_agents]
    agents = history.select(others)
    return Scene(
        time_s=float(time_s),
        dt_s=dt_s,
        scenario_id=scenario.id,
        ego_id=scenario.ego_id,
        ego_states=history.states[e].copy(),
        ego_valid=history.valid[e].copy(),
        ego_size=history.sizes[e].copy(),
        agents=agents,
        roadmap=roadmap,
        route_lanes=scenario.route_lanes,
        route=_route_polyline(roadmap, scenario.route_lanes),
        goal_xy=np.asarray(scenario.goal_xy, dtype=float),
    )


def history_from_tracks(tracks: Tracks, step: int, steps: int) -> StateHistory:
    """The StateHistory of the ``steps`` steps of ``tracks`` ending at ``step`` (padded as invalid before 0)."""
    lo = step - steps + 1
    pad = max(0, -lo)
    states = tracks.states[:, max(lo, 0): step + 1]
    valid = tracks.valid[:, max(lo, 0): step + 1]
    if pad:
        states = np.concatenate([np.zeros((len(tracks.ids), pad, 4)), states], axis=1)
        valid = np.concatenate([np.zeros((len(tracks.ids), pad), dtype=bool), valid], axis=1)
    return StateHistory(tracks.ids, tracks.kinds, states, tracks.sizes, valid)


def history_from_log(log: pd.DataFrame, time_s: float, steps: int, dt_s: float = DT_S) -> StateHistory:
    """The StateHistory of every agent present in the ``steps`` log frames ending at ``time_s``."""
    tracks = tracks_from_log(log, time_s - dt_s * (steps - 1), time_s, dt_s)
    return history_from_tracks(tracks, tracks.steps - 1, steps)
