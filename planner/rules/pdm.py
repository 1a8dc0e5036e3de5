"""PDM-Closed (after Dauner et al. 2023): IDM proposals on shifted centre lines, scored by rules.

Proposals are the route centre line shifted by ``lateral_offsets_m`` x IDM target speeds at
``speed_fractions`` of the desired speed, each rolled out closed loop through the kinematic bicycle
model (``idm.follow_paths``), every one stopping at the stop line of a red (or stoppable amber)
light on the route (planner.rules.signal_stop). The other agents are forecast at constant velocity. The score of a
proposal is ``multiplicative x weighted``:

- multiplicative (0 or 1): no at-fault collision with a forecast agent and no ego corner more than
  ``PDM_OFFROAD_TOLERANCE_M`` outside the drivable area, at any step;
- weighted: ``(5 progress + 5 ttc + 2 comfort) / 12``, where progress is the distance gained along
  the proposal's own (offset) line over the best non-violating proposal's, ttc is 1 unless the
  ego, projected at constant velocity ``TTC_LOOKAHEADS_S`` ahead from any step, would hit a
  forecast agent, and comfort is 1 while the accelerations, jerk and yaw rate stay within comfort
  bounds.

Collisions follow nuPlan's at-fault idea: contacts while the ego stands, or with an agent whose
centre is behind the ego's rear (it drove into the ego), do not count.

In the Plan, ``rewards`` hold the weighted part, ``constraints`` the multiplicative part and
``chosen`` the best product: the first proposal within ``SCORE_TIE_TOLERANCE`` of the best, so that
near-ties go to the centre line at full speed (the proposal order). When every proposal violates,
the one whose first violation comes latest is chosen. ``probabilities`` (c e^r / sum) are
informative only: they do not decide the choice.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from planner.kinematics import BicycleLimits
from planner.plan import Plan, selection_probabilities
from planner.rules.constant_velocity import constant_velocity_states
from planner.rules.idm import RULE_LIMITS, follow_paths, scene_obstacles, window_around
from planner.rules.rollout_kernel import at_fault_hits, comfort_flags
from planner.rules.signal_stop import stop_array
from planner.scene import HORIZON_S, Scene
from sumo_scenarios.geometry import CONTACT_TOLERANCE_M, boxes_offroad

PDM_LATERAL_OFFSETS_M = (0.0, -1.0, 1.0)
PDM_SPEED_FRACTIONS = (1.0, 0.8, 0.6, 0.4, 0.2)
PDM_OFFROAD_TOLERANCE_M = 0.0
"""Stricter than the off-road metric's 0.3 m: plans keep the whole box on the road, leaving the
metric's slack to tracking errors (and a 1 m offset on a 3.2 m lane is not a plan)."""
PDM_LEADER_MARGIN_M = 0.3
"""Lateral clearance below which a proposal follows an agent beside its line instead of passing it."""

WEIGHT_PROGRESS = 5.0
WEIGHT_TTC = 5.0
WEIGHT_COMFORT = 2.0
PROGRESS_MIN_M = 1.0
"""When the best proposal gains less than this, progress does not discriminate (all score 1)."""
TTC_LOOKAHEADS_S = (0.3, 0.6, 0.9)
"""Constant-velocity projections of the ego for the time-to-collision check: TTC below ~1 s fails."""
STOPPED_SPEED_MPS = 0.05
"""An ego slower than this is standing: a contact is then the other agent's fault."""
SCORE_TIE_TOLERANCE = 0.01

# Comfort bounds of nuPlan's planner metrics.
COMFORT_MAX_ACCEL_MPS2 = 2.40
COMFORT_MAX_DECEL_MPS2 = 4.05
COMFORT_MAX_JERK_MPS3 = 4.13
COMFORT_MAX_YAW_RATE_RADPS = 0.95
COMFORT_MAX_LAT_ACCEL_MPS2 = 4.89


@dataclass(frozen=True)
class ProposalScores:
    """Per-proposal (N,) parts of the score."""

    multiplicative: np.ndarray = field(repr=False)
    weighted: np.ndarray = field(repr=False)
    progress: np.ndarray = field(repr=False)
    ttc: np.ndarray = field(repr=False)
    comfort: np.ndarray = field(repr=False)
    first_violation_step: np.ndarray = field(repr=False)  # T when the proposal never violates

    @property
    def total(self) -> np.ndarray:
        return self.multiplicative * self.weighted

    def best(self) -> int:
        """The chosen proposal (see the module docstring)."""
        total = self.total
        if total.max() > 0:
            return int(np.flatnonzero(total >= total.max() - SCORE_TIE_TOLERANCE)[0])
        return int(np.argmax(self.first_violation_step))


def score_proposals(
    states: np.ndarray,
    state0: np.ndarray,
    ego_size: np.ndarray,
    progress_m: np.ndarray,
    agent_states: np.ndarray,
    agent_sizes: np.ndarray,
    drivable_area,
    dt_s: float,
) -> ProposalScores:
    """Score ego proposals (N, T, 4) from ``state0`` (4,) against agents (A, 4) with sizes (A, 2)."""
    n, steps, _ = states.shape
    ego_size = np.asarray(ego_size, dtype=float)
    ttc_steps = [round(t / dt_s) for t in TTC_LOOKAHEADS_S]
    # Agents that cannot come near any proposal within the horizon (plus the TTC look-ahead) are
    # left out: it saves most of the box tests on a busy scene, and changes no answer.
    span_s = (steps + max(ttc_steps)) * dt_s
    ego_reach = np.linalg.norm(states[..., :2] - state0[:2], axis=-1).max()
    ego_reach += states[..., 3].max() * max(ttc_steps) * dt_s
    agent_reach = np.abs(agent_states[:, 3]) * span_s
    radii = (np.hypot(*ego_size) + np.hypot(agent_sizes[:, 0], agent_sizes[:, 1])) / 2.0
    near = np.linalg.norm(agent_states[:, :2] - state0[:2], axis=1) <= ego_reach + agent_reach + radii
    agent_states, agent_sizes = agent_states[near], agent_sizes[near]
    future = constant_velocity_states(agent_states, steps + max(ttc_steps), dt_s)  # (A, T + K, 4)

    # Contacts the ego causes (nuPlan's at-fault rule: a standing ego, or an agent whose centre is
    # behind the ego's rear, i.e. it drove into the ego, does not count), for the plan itself
    # (j = 0) and, for the time to collision, the ego projected at constant velocity k steps ahead
    # from every step against the agents k steps later (j = 1, 2, ...).
    states = np.ascontiguousarray(states, dtype=float)
    hits = at_fault_hits(states, np.array((0, *ttc_steps)), float(dt_s),
                         future, np.ascontiguousarray(agent_sizes, dtype=float), ego_size,
                         CONTACT_TOLERANCE_M, STOPPED_SPEED_MPS)  # (J, N, T)
    collides = hits[0]
    ego_boxes = np.concatenate([states[..., :3], np.broadcast_to(ego_size, (n, steps, 2))], axis=-1)
    offroad = boxes_offroad(drivable_area, ego_boxes, PDM_OFFROAD_TOLERANCE_M)
    violation = collides | offroad
    multiplicative = (~violation.any(axis=1)).astype(float)
    first_violation = np.where(violation.any(axis=1), np.argmax(violation, axis=1), steps)
    ttc_hit = hits[1:].any(axis=(0, 2))

    comfort = comfort_flags(states, float(state0[3]), float(state0[2]), dt_s,
                            COMFORT_MAX_ACCEL_MPS2, COMFORT_MAX_DECEL_MPS2, COMFORT_MAX_JERK_MPS3,
                            COMFORT_MAX_YAW_RATE_RADPS, COMFORT_MAX_LAT_ACCEL_MPS2)

    gained = np.maximum(np.asarray(progress_m, dtype=float), 0.0)
    pool = gained[multiplicative > 0] if (multiplicative > 0).any() else gained
    best = pool.max()
    progress = gained / best if best >= PROGRESS_MIN_M else np.ones(n)
    progress = np.minimum(progress, 1.0)
    ttc = (~ttc_hit).astype(float)
    weighted = (WEIGHT_PROGRESS * progress + WEIGHT_TTC * ttc + WEIGHT_COMFORT * comfort) / (
        WEIGHT_PROGRESS + WEIGHT_TTC + WEIGHT_COMFORT)
    return ProposalScores(multiplicative, weighted, progress, ttc, comfort, first_violation)


class PDMPlanner:
    """Rule-based proposals scored by collision, drivable area, progress, time to collision and comfort."""

    name = "pdm"

    def __init__(
        self,
        horizon_s: float = HORIZON_S,
        lateral_offsets_m: tuple[float, ...] = PDM_LATERAL_OFFSETS_M,
        speed_fractions: tuple[float, ...] = PDM_SPEED_FRACTIONS,
        limits: BicycleLimits = RULE_LIMITS,
    ):
        if not lateral_offsets_m or not speed_fractions:
            raise ValueError("pdm needs at least one lateral offset and one speed fraction")
        if any(not 0 < f <= 1.5 for f in speed_fractions):
            raise ValueError(f"pdm speed fractions must lie in (0, 1.5], got {speed_fractions}")
        self.horizon_s = horizon_s
        # Offset-major order: near-ties go to the earlier offset, then the faster target speed.
        self.offsets_m = np.repeat(np.asarray(lateral_offsets_m, dtype=float), len(speed_fractions))
        self.fractions = np.tile(np.asarray(speed_fractions, dtype=float), len(lateral_offsets_m))
        self.limits = limits

    def reset(self, scenario, recording) -> None:
        """Nothing to prepare: the route and the agents come with every scene."""

    def plan(self, scene: Scene) -> Plan:
        steps = round(self.horizon_s / scene.dt_s)
        ego = scene.ego_now
        window, s_ego = window_around(scene.route, ego, self.horizon_s, self.limits)
        obstacles, idx = scene_obstacles(scene, window)
        corridor_half_width = float(scene.ego_size[1]) / 2.0 + PDM_LEADER_MARGIN_M
        states, s_trace = follow_paths(
            window, ego, self.offsets_m, self.fractions, obstacles, corridor_half_width,
            float(scene.ego_size[0]), steps, scene.dt_s, self.limits,
            stop_s_m=stop_array(scene, s_ego + float(scene.ego_size[0]) / 2.0, len(self.offsets_m)),
        )
        # Distance along each proposal's own line: an offset o to the left of a line turning by
        # d_heading is o * d_heading shorter, so inner offsets do not win progress by cutting curves.
        path_heading = np.interp(s_trace[:, [0, -1]], window.s_m, window.heading_rad)
        turned = path_heading[:, 1] - path_heading[:, 0]
        scores = score_proposals(
            states, ego, scene.ego_size, s_trace[:, -1] - s_trace[:, 0] - self.offsets_m * turned,
            scene.agents.states[idx, -1], scene.agents.sizes[idx], scene.roadmap.drivable_area, scene.dt_s,
        )
        return Plan(
            candidates=states,
            rewards=scores.weighted,
            constraints=scores.multiplicative,
            probabilities=selection_probabilities(scores.weighted, scores.multiplicative),
            chosen=scores.best(),
        )
