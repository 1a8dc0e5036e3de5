"""The planner's output and the protocol every planner follows."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from planner.scene import Scene
    from sumo_scenarios.recording import Recording, Scenario


@dataclass(frozen=True)
class Plan:
    """Candidate trajectories and how they were scored.

    ``candidates`` (N, T, 4) holds ``[x_m, y_m, heading_rad, speed_mps]`` at ``t + dt, ..., t + T dt``
    in the map frame. ``probabilities`` are ``c e^r / sum(c e^r)``. ``attention`` (P,) weighs the scene
    polylines named by ``attention_ids`` (learned planner only). ``executed`` (T, 4), when given, is the
    motion the planner hands the ego instead of the chosen candidate itself (the learned planner's
    speed tracker, planner.tracking).
    """

    candidates: np.ndarray = field(repr=False)
    rewards: np.ndarray = field(repr=False)
    constraints: np.ndarray = field(repr=False)
    probabilities: np.ndarray = field(repr=False)
    chosen: int
    attention: np.ndarray | None = field(default=None, repr=False)
    attention_ids: tuple[str, ...] | None = field(default=None, repr=False)
    planning_time_s: float = 0.0
    executed: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self):
        n = self.candidates.shape[0]
        if self.candidates.ndim != 3 or self.candidates.shape[-1] != 4 or n == 0:
            raise ValueError(f"candidates must be (N>0, T, 4), got {self.candidates.shape}")
        for name in ("rewards", "constraints", "probabilities"):
            if getattr(self, name).shape != (n,):
                raise ValueError(f"{name} must have shape ({n},)")
        if not 0 <= self.chosen < n:
            raise ValueError(f"chosen index {self.chosen} outside 0..{n - 1}")
        if self.executed is not None and self.executed.shape != self.candidates.shape[1:]:
            raise ValueError(f"executed must have shape {self.candidates.shape[1:]}, got {self.executed.shape}")

    @property
    def trajectory(self) -> np.ndarray:
        """The trajectory (T, 4) the ego is to follow: ``executed``, else the chosen candidate."""
        return self.candidates[self.chosen] if self.executed is None else self.executed

    @staticmethod
    def single(trajectory: np.ndarray) -> Plan:
        """A plan with one candidate, for planners that do not score alternatives."""
        traj = np.asarray(trajectory, dtype=float)[None]
        one = np.ones(1)
        return Plan(traj, np.zeros(1), one, one, 0)

    @staticmethod
    def from_scores(candidates: np.ndarray, rewards: np.ndarray, constraints: np.ndarray,
                    constraint_power: float = 1.0, **extra) -> Plan:
        """A plan that picks the most probable candidate under P = c^k e^r / sum(c^k e^r), k =
        ``constraint_power`` (the paper's P: k = 1)."""
        probs = selection_probabilities(rewards, constraints, constraint_power)
        return Plan(np.asarray(candidates, float), np.asarray(rewards, float), np.asarray(constraints, float),
                    probs, int(np.argmax(probs)), **extra)


def selection_probabilities(rewards: np.ndarray, constraints: np.ndarray, constraint_power: float = 1.0) -> np.ndarray:
    """P(tau) = c(tau)^k e^r(tau) / sum_i c(tau_i)^k e^r(tau_i), stable for large rewards; the paper's
    P with k = ``constraint_power`` = 1. A larger k trusts the constraint head more against the
    reward head: the two were trained apart, so the scale between log c and r is a choice.

    When every constraint value is 0 the constraint carries no preference and P falls back to the
    reward softmax.
    """
    r = np.asarray(rewards, dtype=float)
    c = np.clip(np.asarray(constraints, dtype=float), 0.0, 1.0) ** constraint_power
    w = np.exp(r - r.max())
    cw = c * w
    total = cw.sum()
    return cw / total if total > 0 else w / w.sum()


class Planner(Protocol):
    """A planner: told the scenario once per episode, then asked for a plan at every replanning step."""

    name: str

    def reset(self, scenario: Scenario, recording: Recording) -> None: ...

    def plan(self, scene: Scene) -> Plan: ...
