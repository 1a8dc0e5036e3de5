"""The episode metrics of DESIGN section 4, computed from what happened in an episode.

Pure functions over arrays, so that they can be tested on hand-built traces without SUMO. Collision and
off-road use sumo_scenarios.geometry, the same definitions as the training labels.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bridge.kinematic_metrics import comfort, feasibility
from bridge.rule_metrics import (
    driving_direction_compliance,
    red_light_crossings,
    speed_limit_compliance,
)
from sumo_scenarios.geometry import CONTACT_TOLERANCE_M, boxes_offroad, boxes_overlap, make_boxes
from sumo_scenarios.roadmap import RoadMap
from sumo_scenarios.route import Polyline

STUCK_SPEED_MPS = 0.1
STUCK_DURATION_S = 5.0
EXPERT_MOVING_M = 1.0
"""The expert 'was moving' in a window when it travelled at least this far in it."""
SUCCESS_PROGRESS = 0.95
SUCCESS_GOAL_RADIUS_M = 2.0
STOPPED_AGENT_SPEED_MPS = 0.1
EGO_FRONT_FRACTION = 0.25
"""A contact inside the front quarter of the ego box is an ego-front (at-fault) collision."""


@dataclass(frozen=True)
class EpisodeTrace:
    """What happened: ego and agent states at every step (A agents, S steps) and the plans made.

    ``agent_states`` (A, S, 4), ``agent_valid`` (A, S), ``agent_sizes`` (A, 2); ``ego_states`` (S, 4),
    ``ego_size`` (2,); ``expert_states`` (S, 4) the ego's log over the same steps; ``plan_steps`` (P,)
    the steps at which the planner was called and ``plan_candidates`` their candidates (N, T, 4) each;
    ``ego_on_lane`` (S,) whether the ego was within its route lanes (for lateral at-fault collisions);
    ``expert_end_step`` the step of the expert's end (the scenario's ``end_s``; None: the last step),
    after which the episode may go on for its time allowance; ``agent_release_step`` (A,) the step at
    which each agent was handed to SUMO's drivers (-1: never). ``route_lanes`` are the ego's route
    (the lanes whose speed limits hold for it). ``route_front_s_m`` (S,) is the
    arc length of the ego's front bumper along its route, ``stop_lines_s_m`` (L,) that of the stop
    lines of the signalised links on the route, and ``stop_lines_red`` (S, L) whether each was red;
    ``signal_states`` (S, M) the state character of every link of the net's lights (for drawing).
    """

    dt_s: float
    ego_states: np.ndarray = field(repr=False)
    ego_size: np.ndarray = field(repr=False)
    expert_states: np.ndarray = field(repr=False)
    agent_ids: tuple[str, ...]
    agent_states: np.ndarray = field(repr=False)
    agent_valid: np.ndarray = field(repr=False)
    agent_sizes: np.ndarray = field(repr=False)
    ego_on_lane: np.ndarray = field(repr=False)
    plan_steps: tuple[int, ...] = ()
    plan_candidates: tuple[np.ndarray, ...] = field(default=(), repr=False)
    expert_end_step: int | None = None
    agent_release_step: np.ndarray | None = field(default=None, repr=False)
    route_lanes: tuple[str, ...] = ()
    route_front_s_m: np.ndarray | None = field(default=None, repr=False)
    stop_lines_s_m: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    stop_lines_red: np.ndarray | None = field(default=None, repr=False)
    signal_states: np.ndarray | None = field(default=None, repr=False)

    @property
    def end_step(self) -> int:
        """The step of the expert's end."""
        last = self.ego_states.shape[0] - 1
        return last if self.expert_end_step is None else min(self.expert_end_step, last)


def agent_boxes(states: np.ndarray, valid: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Boxes (A, S, 5) from states (A, S, 4), NaN where an agent is absent."""
    boxes = np.concatenate([states[..., :3], np.broadcast_to(sizes[:, None, :], states.shape[:-1] + (2,))], axis=-1)
    boxes = boxes.copy()
    boxes[~valid] = np.nan
    return boxes


@dataclass(frozen=True)
class Collision:
    agent_id: str
    step: int
    at_fault: bool
    kind: str  # "front", "stopped", "lateral", "rear-or-side"


def collisions(trace: EpisodeTrace) -> list[Collision]:
    """First contact of the ego with each agent, classified after nuPlan's at-fault rules."""
    ego = make_boxes(*trace.ego_states[:, :3].T, *trace.ego_size)  # (S, 5)
    others = agent_boxes(trace.agent_states, trace.agent_valid, trace.agent_sizes)  # (A, S, 5)
    hit = boxes_overlap(ego[None], others)  # (A, S)
    out = []
    for a in np.flatnonzero(hit.any(axis=1)):
        k = int(np.argmax(hit[a]))
        out.append(_classify(trace, a, k, ego[k], others[a, k]))
    return sorted(out, key=lambda c: (c.step, c.agent_id))


def _classify(trace: EpisodeTrace, a: int, k: int, ego_box: np.ndarray, other_box: np.ndarray) -> Collision:
    agent_id = trace.agent_ids[a]
    ego_speed = trace.ego_states[k, 3]
    other_speed = trace.agent_states[a, k, 3]
    if other_speed < STOPPED_AGENT_SPEED_MPS and ego_speed >= STOPPED_AGENT_SPEED_MPS:
        return Collision(agent_id, k, True, "stopped")
    length = ego_box[3]
    front = ego_box.copy()
    shift = length * (1.0 - EGO_FRONT_FRACTION) / 2.0
    front[0] += shift * np.cos(ego_box[2])
    front[1] += shift * np.sin(ego_box[2])
    front[3] = length * EGO_FRONT_FRACTION
    if boxes_overlap(front, other_box):
        return Collision(agent_id, k, True, "front")
    if not trace.ego_on_lane[k]:
        return Collision(agent_id, k, True, "lateral")
    return Collision(agent_id, k, False, "rear-or-side")


def offroad_steps(trace: EpisodeTrace, drivable_area) -> np.ndarray:
    """Whether the ego had a corner more than the off-road threshold outside the drivable area, per step."""
    ego = make_boxes(*trace.ego_states[:, :3].T, *trace.ego_size)
    return boxes_offroad(drivable_area, ego)


def is_stuck(trace: EpisodeTrace) -> bool:
    """Slower than STUCK_SPEED_MPS for longer than STUCK_DURATION_S while the expert moved in that window."""
    slow = trace.ego_states[:, 3] < STUCK_SPEED_MPS
    need = int(round(STUCK_DURATION_S / trace.dt_s))
    expert_xy = trace.expert_states[:, :2]
    step_len = np.concatenate([[0.0], np.linalg.norm(np.diff(expert_xy, axis=0), axis=1)])
    travelled = np.cumsum(step_len)
    start = None
    for i, m in enumerate(np.append(slow, False)):
        if m and start is None:
            start = i
        elif not m and start is not None:
            # every window of `need`+1 steps inside this slow run
            for s in range(start, i - need):
                if travelled[s + need] - travelled[s] >= EXPERT_MOVING_M:
                    return True
            start = None
    return False


def arrived(expert_xy: np.ndarray, ego_xy: np.ndarray) -> np.ndarray:
    """Whether ego positions (..., 2) have arrived at the end of the expert's path (P, 2): progress
    along it at least SUCCESS_PROGRESS, or within SUCCESS_GOAL_RADIUS_M of its last point."""
    near = np.linalg.norm(ego_xy - expert_xy[-1], axis=-1) <= SUCCESS_GOAL_RADIUS_M
    return near | (_path_fraction(expert_xy, ego_xy) >= SUCCESS_PROGRESS)


def _path_fraction(expert_xy: np.ndarray, ego_xy: np.ndarray) -> np.ndarray:
    """Arc length of ``ego_xy`` (..., 2) along the expert's path (P, 2) over its length, in [0, 1]."""
    path = Polyline.from_points(expert_xy)
    if path.length_m <= 1e-6:
        return np.ones(np.shape(ego_xy)[:-1])
    return np.clip(path.project(ego_xy) / path.length_m, 0.0, 1.0)


def progress(trace: EpisodeTrace) -> float:
    """The ego's arc length along the expert's path at the expert's end over the expert's, in [0, 1]."""
    expert_xy = trace.expert_states[: trace.end_step + 1, :2]
    return float(_path_fraction(expert_xy, trace.ego_states[trace.end_step, :2]))


def distance_driven(trace: EpisodeTrace) -> float:
    return float(np.linalg.norm(np.diff(trace.ego_states[:, :2], axis=0), axis=1).sum())


RISK_CHUNK_ELEMENTS = 2_000_000
"""Candidate-box comparisons per vectorised batch: bounds the memory of risk_factor."""


def _near_pairs(trace: EpisodeTrace, plan_lo: np.ndarray, plan_hi: np.ndarray, fx: np.ndarray, fy: np.ndarray):
    """(plan, agent) index pairs that could touch: bounding boxes over the horizon, before the boxes.

    ``plan_lo``, ``plan_hi`` (P, 2) bound each plan's candidates; ``fx``, ``fy`` (A, P, T) are the
    agents' positions over each plan's horizon, NaN where absent (ignored by fmin/fmax; never present:
    never near). x and y are kept apart so that every reduction runs over a contiguous last axis.
    """
    gap = np.maximum(_gap(np.fmin.reduce(fx, axis=2), np.fmax.reduce(fx, axis=2), plan_lo[:, 0], plan_hi[:, 0]),
                     _gap(np.fmin.reduce(fy, axis=2), np.fmax.reduce(fy, axis=2), plan_lo[:, 1], plan_hi[:, 1]))
    a_idx, p_idx = np.nonzero(gap <= _pair_reach(trace))  # gap (A, P): box-to-box distance
    return p_idx, a_idx


def _gap(lo, hi, other_lo, other_hi):
    """Distance along one axis between intervals [lo, hi] and [other_lo, other_hi] (negative: overlap)."""
    return np.maximum(lo - other_hi, other_lo - hi)


def _pair_reach(trace: EpisodeTrace) -> float:
    """Centre distance beyond which no ego box meets any agent box: the half diagonals of both."""
    return (np.hypot(*trace.ego_size) + np.hypot(*trace.agent_sizes.T).max()) / 2.0


def risk_factor(trace: EpisodeTrace) -> float:
    """Mean over planning steps of the fraction of candidates that collide with the agents' realised futures.

    Candidates are compared with what the agents actually did in the steps after the plan (the log under
    replay, SUMO's drivers under reactive traffic), as far as the episode goes.
    """
    others = agent_boxes(trace.agent_states, trace.agent_valid, trace.agent_sizes)  # (A, S, 5)
    n_agents, steps = others.shape[:2]
    by_shape: dict[tuple[int, int], list[tuple[int, np.ndarray]]] = {}
    for k, c in zip(trace.plan_steps, trace.plan_candidates, strict=True):
        if k < steps - 1:
            by_shape.setdefault(c.shape[:2], []).append((k, c))
    if not by_shape or n_agents == 0:
        return 0.0
    padded = np.concatenate([others, np.full((n_agents, 1, 5), np.nan)], axis=1)  # step S: absent
    agent_x, agent_y = np.ascontiguousarray(padded[..., 0]), np.ascontiguousarray(padded[..., 1])  # (A, S + 1)
    fractions = []
    for (n, t), plans in by_shape.items():
        ks = np.array([k for k, _ in plans])
        cand = np.stack([c for _, c in plans])  # (P, N, T, 4)
        cx, cy = np.ascontiguousarray(cand[..., 0]), np.ascontiguousarray(cand[..., 1])  # (P, N, T)
        step_lo_x, step_hi_x, step_lo_y, step_hi_y = cx.min(axis=1), cx.max(axis=1), cy.min(axis=1), cy.max(axis=1)  # (P, T)
        future_steps = np.minimum(ks[:, None] + 1 + np.arange(t), steps)  # (P, T); S = past the end
        fx, fy = agent_x[:, future_steps], agent_y[:, future_steps]  # (A, P, T)
        plan_lo = np.stack([step_lo_x.min(axis=1), step_lo_y.min(axis=1)], axis=-1)
        plan_hi = np.stack([step_hi_x.max(axis=1), step_hi_y.max(axis=1)], axis=-1)
        p_idx, a_idx = _near_pairs(trace, plan_lo, plan_hi, fx, fy)
        # Per step of each near pair: the agent against the bounding box of the plan's candidates
        # at that step, so that only (plan, agent, step) triples that could touch build boxes.
        qx, qy = fx[a_idx, p_idx], fy[a_idx, p_idx]  # (Q, T)
        step_gap = np.maximum(_gap(qx, qx, step_lo_x[p_idx], step_hi_x[p_idx]),
                              _gap(qy, qy, step_lo_y[p_idx], step_hi_y[p_idx]))
        reach = (np.hypot(*trace.ego_size) + np.hypot(*trace.agent_sizes[a_idx].T)) / 2.0 + CONTACT_TOLERANCE_M
        q, s = np.nonzero(step_gap <= reach[:, None])  # step_gap (Q, T), NaN: absent
        pp, aa, ss = p_idx[q], a_idx[q], s
        hit = np.zeros((len(plans), n), dtype=bool)
        chunk = max(1, RISK_CHUNK_ELEMENTS // n)
        for lo in range(0, len(pp), chunk):
            p, a, k = pp[lo: lo + chunk], aa[lo: lo + chunk], ss[lo: lo + chunk]
            boxes = make_boxes(*np.moveaxis(cand[p, :, k, :3], -1, 0), *trace.ego_size)  # (R, N, 5)
            future = padded[a, future_steps[p, k]]  # (R, 5)
            row, cand_idx = np.nonzero(boxes_overlap(boxes, future[:, None]))
            hit[p[row], cand_idx] = True
        fractions.extend(hit.mean(axis=1))
    return float(np.mean(fractions))


def red_lights(trace: EpisodeTrace) -> list[tuple[int, int]]:
    """(step, stop line) of each crossing of a stop line on red (bridge.rule_metrics)."""
    if trace.route_front_s_m is None or trace.stop_lines_red is None:
        return []
    return red_light_crossings(trace.route_front_s_m, trace.stop_lines_s_m, trace.stop_lines_red)


def episode_metrics(trace: EpisodeTrace, drivable_area, roadmap: RoadMap | None = None) -> dict[str, float | int | bool | str]:
    """Every metric of one episode as a flat dict (the columns of the results store); the lane rules
    (speed limit, driving direction) need the ``roadmap`` and are left out without it."""
    hits = collisions(trace)
    off = offroad_steps(trace, drivable_area)
    prog = progress(trace)
    collided = bool(hits)
    stuck = is_stuck(trace)
    arrival = arrived(trace.expert_states[: trace.end_step + 1, :2], trace.ego_states[:, :2])
    feasible = feasibility(trace.ego_states, trace.dt_s)
    reds = red_lights(trace)
    lanes = {} if roadmap is None else {**speed_limit_compliance(trace.ego_states, trace.dt_s, roadmap, trace.route_lanes),
                                        **driving_direction_compliance(trace.ego_states, trace.dt_s, roadmap)}
    return {
        "collision": collided,
        "collisions": len(hits),
        "at_fault_collision": any(c.at_fault for c in hits),
        "at_fault_collisions": sum(c.at_fault for c in hits),
        "first_collision_step": hits[0].step if hits else -1,
        "offroad": bool(off.any()),
        "offroad_steps": int(off.sum()),
        "stuck": stuck,
        "progress": prog,
        "arrival_step": int(np.argmax(arrival)) if arrival.any() else -1,
        "success": bool(arrival.any()) and not (collided or off.any() or stuck or feasible["infeasible"] or reds),
        "distance_m": distance_driven(trace),
        "risk_factor": risk_factor(trace),
        **feasible,
        **comfort(trace.ego_states, trace.dt_s),
        "red_light": bool(reds),
        "red_light_crossings": len(reds),
        "first_red_light_step": reds[0][0] if reds else -1,
        **lanes,
    }
