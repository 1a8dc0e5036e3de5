"""The traffic lights during an episode: their states read from SUMO every step, or set from the
recording's signal log, and the links of the ego's route that the red-light metric watches.

Where the recording has a signal log, SUMO's lights are set to it (a light is switched when its
logged state changes): what the recorded drivers saw is what the planner and SUMO's drivers see, also
for lights that were actuated or came from a dataset. Without one, SUMO runs the net's own programs,
which are those the recording ran under when SUMO made it (its clock starts at the same time).
"""

from __future__ import annotations

from types import ModuleType

import numpy as np

from planner.scene import SIGNAL_RADIUS_M, SignalState
from sumo_scenarios.roadmap import RoadMap
from sumo_scenarios.route import Polyline
from sumo_scenarios.signals import SignalTimeline


class Signals:
    """The states of every link of ``roadmap.signal_links`` at the current step."""

    def __init__(self, api: ModuleType, roadmap: RoadMap, timeline: SignalTimeline | None):
        self.api = api
        self.links = roadmap.signal_links
        self.timeline = timeline
        self.lights = tuple(dict.fromkeys(link.tls_id for link in self.links))
        self._index = np.array([link.link_index for link in self.links], dtype=int)
        self._light_of = np.array([self.lights.index(link.tls_id) for link in self.links], dtype=int)
        self._set: dict[str, str] = {}
        self.stop_xy = np.array([roadmap.lanes[link.from_lane].shape[-1] for link in self.links]).reshape(-1, 2)
        c = api.constants
        self._vars = (c.TL_RED_YELLOW_GREEN_STATE, c.TL_NEXT_SWITCH)
        for tls in self.lights:
            api.trafficlight.subscribe(tls, self._vars)

    def apply_log(self, t_s: float) -> None:
        """Set the lights that the signal log holds to their logged state at ``t_s`` (before the step)."""
        if self.timeline is None:
            return
        for tls in self.lights:
            state = self.timeline.state(tls, t_s)
            if state is not None and self._set.get(tls) != state:
                self.api.trafficlight.setRedYellowGreenState(tls, state)
                self._set[tls] = state

    def read(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Each link's state character (L,) and the seconds to its light's next switch (L,), after the
        step that brought the log to ``t_s`` (the logged switch times where the log holds the light)."""
        if not self.links:
            return np.zeros(0, dtype="U1"), np.zeros(0)
        results = self.api.trafficlight.getAllSubscriptionResults()
        now = self.api.simulation.getTime()
        state_k, switch_k = self._vars
        states, to_switch = [], []
        for tls in self.lights:
            state, next_switch = results[tls][state_k], results[tls][switch_k]
            logged = self.timeline.time_to_switch_s(tls, t_s) if self.timeline and tls in self.timeline.lights else None
            states.append(state)
            to_switch.append(logged if logged is not None else max(float(next_switch) - now, 0.0))
        chars = np.array([states[li][i] if i < len(states[li]) else "O" for li, i in zip(self._light_of, self._index,
                                                                                             strict=True)], dtype="U1")
        return chars, np.array(to_switch)[self._light_of]

    def near(self, xy: np.ndarray, states: np.ndarray, to_switch: np.ndarray,
             radius_m: float = SIGNAL_RADIUS_M) -> SignalState:
        """The links whose stop line lies within ``radius_m`` of ``xy``, for the planner's scene."""
        if not self.links:
            return SignalState.empty()
        idx = np.flatnonzero(np.hypot(*(self.stop_xy - xy).T) <= radius_m)
        return SignalState(
            tls_ids=tuple(self.links[i].tls_id for i in idx),
            from_lanes=tuple(self.links[i].from_lane for i in idx),
            via_lanes=tuple(self.links[i].via_lane for i in idx),
            to_lanes=tuple(self.links[i].to_lane for i in idx),
            states="".join(states[idx]),
            time_to_switch_s=to_switch[idx].astype(float),
            stop_xy=self.stop_xy[idx].astype(float),
        )


def stop_line_s(route: Polyline, stop_xy: np.ndarray) -> np.ndarray:
    """Arc lengths (L,) of stop lines (L, 2) along a route."""
    return route.project(stop_xy) if len(stop_xy) else np.zeros(0)
