"""Constraint labels of candidate trajectories (DESIGN section 4, the paper's labelling scheme).

Two schemes (``LABEL_SCHEMES``). ``paper``: a candidate is labelled 0 when it violates an active
constraint kind, 1 when it is the candidate nearest the ground truth and violates none, and -1
(unlabelled) otherwise. ``all`` (issue 10): every candidate that violates no active kind is a 1, so
that c learns on every candidate instead of about a quarter of them (with the paper's scheme the mean
c was 0.12-0.29 and closed-loop AUROC 0.71). The violations:

- collision: the ego box along the candidate overlaps an agent's logged future box at the same step;
- out-of-map: a corner of the ego box lies more than 0.3 m outside the drivable area at some step;
- stuck: the candidate moves less than 1 m over the horizon (it stays stationary for the whole
  horizon T) while the expert moves at least 1 m, and at least one other candidate is neither stuck
  nor colliding nor off-road (the paper labels stuck only "if there exists at least one safe and
  non-stationary trajectory", so that waiting in a jam or at a red light is never a violation).

All geometry comes from sumo_scenarios.geometry, vectorised over candidates x steps x agents.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sumo_scenarios.geometry import OFFROAD_THRESHOLD_M, boxes_offroad, boxes_overlap

STUCK_DISTANCE_M = 1.0
"""A candidate (or the expert) that moves less than this over the horizon is stationary."""

UNLABELLED, VIOLATING, BEST = -1, 0, 1
SAFE = BEST
"""Under the ``all`` scheme every non-violating candidate carries the label the paper gives the best."""
LABEL_SCHEMES = ("all", "paper")


@dataclass(frozen=True)
class LabelKinds:
    """Which violations label a candidate 0 (a variant of the paper's Table I)."""

    collision: bool = True
    offroad: bool = True
    stuck: bool = True

    @property
    def any(self) -> bool:
        return self.collision or self.offroad or self.stuck


@dataclass(frozen=True)
class Violations:
    """Per-candidate violation flags (N,) and the labels that follow from them."""

    collision: np.ndarray
    offroad: np.ndarray
    stuck: np.ndarray
    best: int
    labels: np.ndarray  # (N,) int8 in {-1, 0, 1}

    @property
    def any(self) -> np.ndarray:
        """(N,) whether a candidate collides, leaves the map or is stuck, whatever kinds label it."""
        return self.collision | self.offroad | self.stuck


def travelled_m(start_xy: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Path length (...,) from ``start_xy`` (2,) through the points (..., T, 2)."""
    first = np.linalg.norm(xy[..., 0, :] - start_xy, axis=-1)
    return first + np.linalg.norm(np.diff(xy, axis=-2), axis=-1).sum(axis=-1)


def collides(candidates: np.ndarray, ego_size: np.ndarray, agent_boxes: np.ndarray) -> np.ndarray:
    """(N,) whether candidates (N, T, 4) overlap agents' boxes (A, T, 5) (NaN where absent) at the same step."""
    if agent_boxes.shape[0] == 0:
        return np.zeros(len(candidates), dtype=bool)
    ego = np.concatenate([candidates[..., :3], np.broadcast_to(ego_size, candidates.shape[:-1] + (2,))], axis=-1)
    # (N, T, 1, 5) against (1, T, A, 5) -> (N, T, A)
    hit = boxes_overlap(ego[:, :, None, :], np.swapaxes(agent_boxes, 0, 1)[None])
    return hit.any(axis=(1, 2))


def offroad(candidates: np.ndarray, ego_size: np.ndarray, drivable_area,
            threshold_m: float = OFFROAD_THRESHOLD_M) -> np.ndarray:
    """(N,) whether a corner of the ego box leaves ``drivable_area`` by more than ``threshold_m``."""
    ego = np.concatenate([candidates[..., :3], np.broadcast_to(ego_size, candidates.shape[:-1] + (2,))], axis=-1)
    return boxes_offroad(drivable_area, ego, threshold_m).any(axis=1)


def constraint_labels(
    candidates: np.ndarray,
    expert: np.ndarray,
    start_xy: np.ndarray,
    ego_size: np.ndarray,
    agent_boxes: np.ndarray,
    drivable_area,
    kinds: LabelKinds,
    scheme: str = "paper",
) -> Violations:
    """Label candidates (N, T, 4) against the expert's future (T, 4), all in the map frame, under
    ``scheme`` (one of ``LABEL_SCHEMES``).

    ``start_xy`` is the ego's current position, ``agent_boxes`` (A, T, 5) the other agents' logged
    futures at the candidates' steps. The best candidate minimises the squared L2 distance to the
    expert over the whole trajectory (positions), the paper's s(tau, tau_gt).
    """
    n = len(candidates)
    col = collides(candidates, ego_size, agent_boxes)
    off = offroad(candidates, ego_size, drivable_area)
    moved = travelled_m(start_xy, candidates[..., :2])
    expert_moves = travelled_m(start_xy, expert[..., :2]) >= STUCK_DISTANCE_M
    stationary = moved < STUCK_DISTANCE_M
    safe_moving = ~stationary & ~col & ~off
    stuck = stationary & expert_moves & safe_moving.any()
    violating = np.zeros(n, dtype=bool)
    if kinds.collision:
        violating |= col
    if kinds.offroad:
        violating |= off
    if kinds.stuck:
        violating |= stuck
    best = int(np.argmin(((candidates[..., :2] - expert[None, :, :2]) ** 2).sum(axis=(1, 2))))
    if scheme not in LABEL_SCHEMES:
        raise ValueError(f"label scheme must be one of {LABEL_SCHEMES}, got {scheme!r}")
    labels = np.full(n, UNLABELLED, dtype=np.int8)
    if kinds.any:
        if scheme == "all":
            labels[:] = SAFE
        elif not violating[best]:
            labels[best] = BEST
        labels[violating] = VIOLATING
    return Violations(col, off, stuck, best, labels)
