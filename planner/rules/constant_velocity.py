"""Constant velocity: the ego (or a forecast agent) keeps its current speed and heading."""

from __future__ import annotations

import numpy as np

from planner.plan import Plan
from planner.scene import HORIZON_S, Scene


def constant_velocity_states(states: np.ndarray, steps: int, dt_s: float) -> np.ndarray:
    """States (..., T, 4) at t + dt, ..., t + T dt of states (..., 4) moving straight at their speed."""
    states = np.asarray(states, dtype=float)
    t = dt_s * np.arange(1, steps + 1)
    heading = states[..., 2, None]
    dist = states[..., 3, None] * t
    out = np.empty(states.shape[:-1] + (steps, 4))
    out[..., 0] = states[..., 0, None] + dist * np.cos(heading)
    out[..., 1] = states[..., 1, None] + dist * np.sin(heading)
    out[..., 2] = heading
    out[..., 3] = states[..., 3, None]
    return out


class ConstantVelocityPlanner:
    """Holds the ego's current speed and heading for the whole horizon (a baseline that never brakes)."""

    name = "constant-velocity"

    def __init__(self, horizon_s: float = HORIZON_S):
        self.horizon_s = horizon_s

    def reset(self, scenario, recording) -> None:
        """Nothing to prepare: the plan depends on the current state only."""

    def plan(self, scene: Scene) -> Plan:
        steps = round(self.horizon_s / scene.dt_s)
        return Plan.single(constant_velocity_states(scene.ego_now, steps, scene.dt_s))
