"""The expert: the ego's own logged future (the upper bound under log replay)."""

from __future__ import annotations

import numpy as np

from planner.plan import Plan
from planner.scene import HORIZON_S, Scene
from sumo_scenarios.errors import DataError
from sumo_scenarios.recording import Recording, Scenario

_END_TOLERANCE_S = 1e-6
"""Times later than the last log row by more than this are past the end of the log."""


class ExpertPlanner:
    """Replays the logged states of the scenario's ego at ``t + dt, ..., t + T dt``.

    Between log rows the states are interpolated linearly (headings unwrapped first), so on the
    log's own time grid they are the logged values. Past the end of the log the ego holds its last
    pose with speed 0.
    """

    name = "expert"

    def __init__(self, horizon_s: float = HORIZON_S):
        self.horizon_s = horizon_s
        self._times_s: np.ndarray | None = None
        self._states: np.ndarray | None = None

    def reset(self, scenario: Scenario, recording: Recording) -> None:
        self._times_s, self._states = _logged_track(recording, scenario)

    def plan(self, scene: Scene) -> Plan:
        if self._times_s is None:
            raise RuntimeError("ExpertPlanner.plan called before reset")
        steps = round(self.horizon_s / scene.dt_s)
        times = scene.time_s + scene.dt_s * np.arange(1, steps + 1)
        traj = np.stack([np.interp(times, self._times_s, self._states[:, i]) for i in range(4)], axis=-1)
        past_end = times > self._times_s[-1] + _END_TOLERANCE_S
        traj[past_end, :3] = self._states[-1, :3]
        traj[past_end, 3] = 0.0
        return Plan.single(traj)


_TRACKS: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def _logged_track(recording: Recording, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Times (R,) and states (R, 4) of the ego's log rows, headings unwrapped (read-only; cached per
    log file version and ego: a batch runs the expert on every scenario of a recording)."""
    log_path = recording.root / "log.parquet"
    key = (str(log_path), log_path.stat().st_mtime_ns, scenario.ego_id)
    if key not in _TRACKS:
        log = recording.log
        rows = log[log["agent_id"] == scenario.ego_id].sort_values("t")
        if rows.empty:
            raise DataError(log_path, "agent_id", f"rows of the ego {scenario.ego_id!r} of scenario {scenario.id!r}", "none")
        times = rows["t"].to_numpy(dtype=float)
        states = rows[["x", "y", "heading", "speed"]].to_numpy(dtype=float)
        states[:, 2] = np.unwrap(states[:, 2])
        times.flags.writeable = states.flags.writeable = False
        _TRACKS[key] = times, states
    return _TRACKS[key]
