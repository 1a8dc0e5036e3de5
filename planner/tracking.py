"""How the learned planner turns its chosen plan into the motion the ego is handed: a speed tracker.

The bridge moves the ego to its plan's next state, and the learned planner replans every 0.1 s. Its
plans copy human departures, which ramp the acceleration up from zero over about a second, so the
first 0.1 s of a plan from rest moves the car by millimetres; the next plan then starts from rest
again, and the car hardly gets going (issue 10: on the 10 departure scenes of ``ind:val:15`` the
chosen plans moved 2.9 m in 3 s on average, the drives that replan every step 1.0 m, and 1 m or
more in only one scene; docs/results.md, tenth round). A tracker that steers towards where the
plan's speed is going, as nuPlan's LQR tracker follows the planned speed over a horizon of steps,
executes what the plan means rather than its first instant.

Per step from the ego's current state: the plan's own acceleration over that step, or, when the
plan speeds up, the acceleration that reaches the plan's speed ``lookahead_s`` later if that is
larger; braking is executed as the plan brakes (read ahead, it slowed a car where its log held its
speed). The yaw rate turns the heading onto the plan's heading at that step. The result is stepped
through the kinematic bicycle's formulas (``step_floats``), so it is as feasible as any plan;
``lookahead_s = 0`` returns the plan unchanged.
"""

from __future__ import annotations

import numpy as np

from planner.kinematics import DEFAULT_LIMITS, BicycleLimits, step_floats
from planner.vectorize import wrap_angle

TRACK_LOOKAHEAD_S = 1.5
"""How far ahead the tracker reads the plan's speed: the best of 0.5, 1 and 1.5 s on the 60
validation episodes for two runs (docs/results.md, tenth round)."""


def default_lookahead_s(smoothing_tau_s: float, requested_s: float | None = None) -> float:
    """The tracker's lookahead: ``requested_s`` when given, else the default for a model with that
    control low-pass: TRACK_LOOKAHEAD_S without one, none (0: the plan itself) with one. Checkpoints
    trained with the paper's low-pass lag in their turns, and driven faster through the tracker they
    left the road more often on validation (`collision+offroad` of 2026-12-20 0 % to 10 % of the inD
    episodes; docs/results.md, tenth round)."""
    if requested_s is not None:
        if not requested_s >= 0:
            raise ValueError(f"track_lookahead_s must be at least 0 s, got {requested_s}")
        return float(requested_s)
    return 0.0 if smoothing_tau_s > 0 else TRACK_LOOKAHEAD_S


def tracked_trajectory(plan: np.ndarray, now: np.ndarray, dt_s: float, lookahead_s: float = TRACK_LOOKAHEAD_S,
                       limits: BicycleLimits = DEFAULT_LIMITS, first: int | None = None) -> np.ndarray:
    """The states (T, 4) the tracker drives along ``plan`` (T, 4, map frame, at t + dt, ..., t + T dt)
    from the ego's state ``now`` (4,); only the first ``first`` of them when given."""
    plan = np.asarray(plan, dtype=np.float64)
    if lookahead_s <= 0:
        return plan[:first]
    steps = plan.shape[0]
    ahead = max(1, int(round(lookahead_s / dt_s)))
    planned_speed = [float(now[3]), *plan[:, 3].tolist()]
    headings = plan[:, 2].tolist()
    state = [float(v) for v in now]
    out = []
    for i in range(steps if first is None else min(first, steps)):
        own = (planned_speed[i + 1] - planned_speed[i]) / dt_s
        k = min(i + ahead, steps)
        reach = (planned_speed[k] - state[3]) / ((k - i) * dt_s)
        accel = reach if own >= 0 and reach > own else own
        yaw_rate = float(wrap_angle(headings[i] - state[2])) / dt_s
        state = step_floats(state, accel, yaw_rate, dt_s, limits)
        out.append(state)
    return np.array(out, dtype=np.float64).reshape(-1, 4)
