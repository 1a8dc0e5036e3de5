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
SIGNAL_RADIUS_M = 100.0
"""Traffic-light links whose stop line is this near the ego are in its scene: from 100 m a car at
50 km/h stops at 1 m/s²."""
STOP_STATES = frozenset("ryu")
"""Link states a driver stops for: red, amber (where it can still stop) and red-amber."""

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
class SignalState:
    """The traffic-light controlled links near the ego at one instant (L links).

    A link is one connection through a signalised junction: from the end of ``from_lanes[i]`` (its
    stop line, at ``stop_xy[i]``) through ``via_lanes[i]`` (the junction lane, '' when none) onto
    ``to_lanes[i]``, controlled by light ``tls_ids[i]``. ``states[i]`` is SUMO's link state: ``r``
    red, ``y`` amber, ``g``/``G`` green (minor / with priority), ``s`` green after stopping, ``u``
    red-amber, ``o``/``O`` off (blinking / no signal). ``time_to_switch_s`` (L,) is the time until the
    light next changes (inf where not known).
    """

    tls_ids: tuple[str, ...]
    from_lanes: tuple[str, ...]
    via_lanes: tuple[str, ...]
    to_lanes: tuple[str, ...]
    states: str
    time_to_switch_s: np.ndarray = field(repr=False)  # (L,)
    stop_xy: np.ndarray = field(repr=False)  # (L, 2)

    def __post_init__(self):
        n = len(self.tls_ids)
        if not (len(self.from_lanes) == len(self.via_lanes) == len(self.to_lanes) == len(self.states) == n):
            raise ValueError("tls_ids, from_lanes, via_lanes, to_lanes and states must have one entry per link")
        if self.time_to_switch_s.shape != (n,) or self.stop_xy.shape != (n, 2):
            raise ValueError(f"time_to_switch_s must be ({n},) and stop_xy ({n}, 2)")

    def __len__(self) -> int:
        return len(self.tls_ids)

    @staticmethod
    def empty() -> SignalState:
        """No traffic light near the ego (a scene of a net or a dataset without signals)."""
        return SignalState((), (), (), (), "", np.zeros(0), np.zeros((0, 2)))

    def on_route(self, route_lanes: tuple[str, ...]) -> np.ndarray:
        """Indices of the links a route drives through (route_link_indices)."""
        return route_link_indices(self.from_lanes, self.via_lanes, self.to_lanes, route_lanes)


def route_link_indices(from_lanes, via_lanes, to_lanes, route_lanes: tuple[str, ...]) -> np.ndarray:
    """Indices of the links (given by their lanes) that a route drives through: from a route lane onto
    the next one (the junction lane or, where the route skips it, the lane after the junction)."""
    out = []
    for i, (lane, via, to) in enumerate(zip(from_lanes, via_lanes, to_lanes, strict=True)):
        if lane in route_lanes:
            j = route_lanes.index(lane)
            if j + 1 < len(route_lanes) and route_lanes[j + 1] in (via, to):
                out.append(i)
    return np.array(out, dtype=int)


@dataclass(frozen=True)
class Scene:
    """What a planner sees at ``time_s``: the ego, the agents around it, the map and the route.

    All coordinates are in the map frame. ``agents`` excludes the ego and holds at most
    ``MAX_AGENTS`` agents within ``SCENE_RADIUS_M``, nearest first. ``signals`` holds the links of
    traffic lights within ``SIGNAL_RADIUS_M`` (empty where there are none, or no signal data).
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
    signals: SignalState = field(default_factory=SignalState.empty, repr=False)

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


def scenario_route(roadmap: RoadMap, scenario: Scenario) -> Polyline:
    """The centre line of a scenario's route (built once per map and route)."""
    return _route_polyline(roadmap, scenario.route_lanes)


def build_scene(
    history: StateHistory,
    *,
    time_s: float,
    scenario: Scenario,
    roadmap: RoadMap,
    dt_s: float = DT_S,
    radius_m: float = SCENE_RADIUS_M,
    max_agents: int = MAX_AGENTS,
    signals: SignalState | None = None,
) -> Scene:
    """The scene of ``scenario``'s ego at ``time_s`` from a history that holds the ego and the agents
    (and the traffic-light links near it, when known)."""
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
        signals=SignalState.empty() if signals is None else signals,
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
