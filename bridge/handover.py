"""How well the hand-over of logged vehicles to SUMO's drivers went, per episode.

Pure functions over arrays (agents x steps), so that the figures can be computed for any run that
kept its trace, and tested without SUMO. Definitions in docs/metrics.md ("Hand-over figures").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sumo_scenarios.geometry import boxes_overlap, make_boxes
from sumo_scenarios.route import Polyline

EMERGENCY_DECEL_MPS2 = 7.0
"""Braking harder than this is an emergency: harder than any vehicle of the bundled generated logs
brakes (6.2 m/s² at most; their drivers' deceleration is 4.5), short of SUMO's emergency deceleration
of a car (9 m/s²), where SUMO's drivers end up when a hand-over leaves them no room."""
DRIFT_AFTER_S = 5.0
"""The along-path drift of a released vehicle is measured this long after its release."""


@dataclass(frozen=True)
class HandoverTrace:
    """The other agents of an episode (A agents, S steps): what the simulation had and what the log had.

    ``sim_states``/``sim_valid`` what SUMO reported (the log for replayed agents), ``log_states``/
    ``log_valid`` the log, ``sizes`` (A, 2), ``release_step`` (A,) the step of each agent's release
    (-1: never released), ``candidates`` (A,) the agents SUMO's drivers were to take over (present
    after the history), ``route_ends_net`` (A,) whether an agent's route ends where the net does,
    ``ego_boxes`` (S, 5) the ego as simulated and ``expert_boxes`` (S, 5) its log.
    """

    dt_s: float
    sim_states: np.ndarray = field(repr=False)
    sim_valid: np.ndarray = field(repr=False)
    log_states: np.ndarray = field(repr=False)
    log_valid: np.ndarray = field(repr=False)
    sizes: np.ndarray = field(repr=False)
    release_step: np.ndarray = field(repr=False)
    candidates: np.ndarray = field(repr=False)
    route_ends_net: np.ndarray = field(repr=False)
    ego_boxes: np.ndarray = field(repr=False)
    expert_boxes: np.ndarray = field(repr=False)


def _boxes(states: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    return make_boxes(states[..., 0], states[..., 1], states[..., 2], sizes[..., 0], sizes[..., 1])


def removed_early(h: HandoverTrace) -> np.ndarray:
    """Released agents that SUMO removed (at the end of their route) at a step where their log goes on,
    (A,) bool."""
    steps = np.arange(h.sim_valid.shape[1])
    after = (h.release_step[:, None] >= 0) & (steps[None] > h.release_step[:, None])
    return (after & h.log_valid & ~h.sim_valid).any(axis=1)


def release_pose_errors(h: HandoverTrace) -> np.ndarray:
    """Distance (m) between each released agent's first SUMO-driven position (the step after its
    release) and its log at that step; NaN where either is missing."""
    out = np.full(len(h.release_step), np.nan)
    for a in np.flatnonzero(h.release_step >= 0):
        k = h.release_step[a] + 1
        if k < h.sim_valid.shape[1] and h.sim_valid[a, k] and h.log_valid[a, k]:
            out[a] = float(np.hypot(*(h.sim_states[a, k, :2] - h.log_states[a, k, :2])))
    return out


def release_overlaps(h: HandoverTrace) -> int:
    """Pairs (released agent, other agent or the ego) whose boxes overlap at the release step where
    their logged boxes do not."""
    count = 0
    for k in np.unique(h.release_step[h.release_step >= 0]):
        new = np.flatnonzero(h.release_step == k)
        sim = _boxes(h.sim_states[:, k], h.sizes)
        sim[~h.sim_valid[:, k]] = np.nan
        log = _boxes(h.log_states[:, k], h.sizes)
        log[~h.log_valid[:, k]] = np.nan
        sim_all = np.concatenate([sim, h.ego_boxes[k][None]])
        log_all = np.concatenate([log, h.expert_boxes[k][None]])
        hit = boxes_overlap(sim[new][:, None], sim_all[None]) & ~boxes_overlap(log[new][:, None], log_all[None])
        hit[np.arange(len(new)), new] = False  # an agent does not overlap itself
        # A pair of two agents released at the same step is counted once.
        both = np.isin(np.arange(len(sim_all)), new)[None] & (np.arange(len(sim_all))[None] < new[:, None])
        count += int((hit & ~both).sum())
    return count


def emergency_brakers(h: HandoverTrace) -> np.ndarray:
    """Released agents that braked harder than EMERGENCY_DECEL_MPS2 at some step after release, (A,)."""
    speed = h.sim_states[..., 3]
    decel = -np.diff(speed, axis=1) / h.dt_s  # (A, S-1), step k -> k+1
    steps = np.arange(decel.shape[1])
    driven = (h.release_step[:, None] >= 0) & (steps[None] >= h.release_step[:, None])
    both = h.sim_valid[:, :-1] & h.sim_valid[:, 1:]
    return (driven & both & (decel > EMERGENCY_DECEL_MPS2 + 1e-9)).any(axis=1)


def along_path_drift(h: HandoverTrace, after_s: float = DRIFT_AFTER_S) -> np.ndarray:
    """Signed arc-length (m) along each released agent's logged path between where SUMO had it
    ``after_s`` after its release and where its log had it then (positive: ahead of its log); NaN where
    the episode, the log or the vehicle does not last that long."""
    out = np.full(len(h.release_step), np.nan)
    lag = int(round(after_s / h.dt_s))
    for a in np.flatnonzero(h.release_step >= 0):
        k = h.release_step[a] + lag
        if k >= h.sim_valid.shape[1] or not (h.sim_valid[a, k] and h.log_valid[a, k]):
            continue
        path_xy = h.log_states[a, h.log_valid[a], :2]
        step_len = np.linalg.norm(np.diff(path_xy, axis=0), axis=1)
        if step_len.sum() <= 1e-6:
            out[a] = float(np.hypot(*(h.sim_states[a, k, :2] - h.log_states[a, k, :2])))
            continue
        path = Polyline.from_points(path_xy)
        s = path.project(np.stack([h.sim_states[a, k, :2], h.log_states[a, k, :2]]))
        out[a] = float(s[0] - s[1])
    return out


def handover_figures(h: HandoverTrace) -> dict[str, float | int]:
    """The per-episode hand-over columns of the results (docs/metrics.md)."""
    released = h.release_step >= 0
    errors = release_pose_errors(h)
    early = removed_early(h)
    drift = np.abs(along_path_drift(h))
    return {
        "handed_over": int(released.sum()),
        "kept_replayed": int((h.candidates & ~released).sum()),
        "vanished": int((early & ~h.route_ends_net).sum()),
        "left_net": int((early & h.route_ends_net).sum()),
        "release_pose_error_max_m": float(np.nanmax(errors)) if np.isfinite(errors).any() else 0.0,
        "release_overlaps": release_overlaps(h),
        "emergency_brakes": int(emergency_brakers(h).sum()),
        "drift_5s_m": float(np.nanmean(drift)) if np.isfinite(drift).any() else float("nan"),
        "drift_5s_n": int(np.isfinite(drift).sum()),
    }
