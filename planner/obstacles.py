"""Obstacle samples: a car standing on the ego's logged path, with stopping behind it as the target.

The generated logs seldom hold a car standing in the ego's way closer than the ego could drive, so
the constraint head never learned that driving through one collides (issue 10: c was 0.95 on the
candidates through a car standing 12 m ahead), and the motion and reward heads never saw a stop for
one. An obstacle sample takes a logged sample whose log moves, puts a standing car on its logged
path (uniformly between the nearest point where braking at ``max_decel_mps2`` still stops the ego
``OBSTACLE_MIN_GAP_M`` before it and the end of the path its log drives over the horizon, or the
first ``CLOSE_RANGE_M`` beyond that nearest point where the log drives less far: a slow or
creeping ego in a jam, which otherwise never met a car standing just ahead and crept into one in
closed loop, issue 10), and replaces the logged future
by the stop behind it (``planner.stops``: along the route, IDM's braking, the same menu item the
planner gets); the car joins the agents' future boxes, so that the
labels mark every candidate through it as a collision. A placement that overlaps another agent now
or later, or that the stop does not stay behind (with room left to stop at the largest
deceleration where stopping takes longer than the horizon), is dropped.

A share ``beside_fraction`` of the copies puts the car beside the logged path instead, a lateral
clearance of ``BESIDE_CLEARANCE_M`` from the ego's box as it passes, and keeps the logged future as
the target: with only cars in the way to learn from, the planner braked hard for a truck parked
3.8 m to the side of a free road (issue 10); these teach it that a car it passes is no reason to stop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.scene import StateHistory
from sumo_scenarios.geometry import boxes_overlap

OBSTACLE_ID = "conplan-obstacle"
OBSTACLE_SIZE_M = (4.5, 1.8)
BESIDE_CLEARANCE_M = (0.3, 1.5)
"""The lateral gap between the ego's box and a car standing beside its path, drawn uniformly."""
MIN_TRAVEL_M = 0.5
"""A log that moves less than this over the horizon gets no car: its target would not change."""


@dataclass(frozen=True)
class ObstacleConfig:
    """Which samples get an obstacle copy (uniform draws), and how hard stopping for it may be."""

    fraction: float = 0.5  # share of the samples that get one obstacle copy; 0 = off
    max_decel_mps2: float = 3.5
    min_gap_m: float = 0.5  # the closest a car stands to where the ego could stop: the gap a queue leaves
    close_range_m: float = 3.0  # where the log drives less far, placements span this much past the nearest
    beside_fraction: float = 0.5  # share of the copies whose car stands beside the path, the log kept
    seed: int = 1

    def __post_init__(self):
        if (not 0.0 <= self.fraction <= 1.0 or not self.max_decel_mps2 > 0 or self.min_gap_m < 0
                or self.close_range_m < 0 or not 0.0 <= self.beside_fraction <= 1.0):
            raise ValueError(f"bad ObstacleConfig: {self}")


def place_obstacle(now: np.ndarray, future: np.ndarray, ego_length_m: float, config: ObstacleConfig,
                   u: float) -> np.ndarray | None:
    """The standing car's box (5,) on the logged path (``now`` (4,), ``future`` (T, 4)), at the share
    ``u`` in [0, 1] of the way from the nearest placement (braking from the current speed at
    ``max_decel_mps2`` stops the ego's front ``min_gap_m`` before the car's rear) to the farther of
    the end of the logged path and ``close_range_m`` beyond the nearest (the path continued
    straight); None where the log moves less than ``MIN_TRAVEL_M``, or where it does not drive
    past the nearest placement and ``close_range_m`` is 0."""
    length, width = OBSTACLE_SIZE_M
    path = np.concatenate([now[None, :3], future[:, :3]])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path[:, :2], axis=0), axis=1))])
    braking = float(now[3]) ** 2 / (2.0 * config.max_decel_mps2)
    nearest = ego_length_m / 2.0 + braking + config.min_gap_m + length / 2.0
    farthest = max(arc[-1] - length / 2.0, nearest + config.close_range_m)
    if arc[-1] < MIN_TRAVEL_M or farthest < nearest or (config.close_range_m == 0 and arc[-1] - length / 2.0 < nearest):
        return None
    reach = nearest + u * (farthest - nearest)
    beyond = max(reach - arc[-1], 0.0)
    heading = np.interp(min(reach, arc[-1]), arc, np.unwrap(path[:, 2]))
    x, y = (np.interp(min(reach, arc[-1]), arc, path[:, k]) for k in (0, 1))
    return np.array([x + beyond * np.cos(heading), y + beyond * np.sin(heading), heading, length, width])


def beside(box: np.ndarray, ego_width_m: float, clearance_m: float, side: float) -> np.ndarray:
    """``box`` (5,) moved sideways (``side`` +1: to the left of its heading, -1: right) until
    ``clearance_m`` separates it from an ego of ``ego_width_m`` driving through its old place."""
    shift = side * ((box[4] + ego_width_m) / 2.0 + clearance_m)
    out = box.copy()
    out[0] -= shift * np.sin(box[2])
    out[1] += shift * np.cos(box[2])
    return out


def blocks_nothing(box: np.ndarray, history: StateHistory, ego: int, agent_boxes: np.ndarray) -> bool:
    """Whether the standing ``box`` (5,) is clear of every other agent now and over their future
    boxes (A, T, 5)."""
    others = np.flatnonzero((np.arange(len(history.ids)) != ego) & history.valid[:, -1])
    now = np.concatenate([history.states[others, -1, :3], history.sizes[others]], axis=1)
    return not (boxes_overlap(box[None], now).any() or boxes_overlap(box[None, None], agent_boxes).any())


def with_obstacle(history: StateHistory, box: np.ndarray) -> StateHistory:
    """``history`` with a car standing at ``box`` over all of it."""
    h = history.states.shape[1]
    state = np.tile(np.array([box[0], box[1], box[2], 0.0]), (1, h, 1))
    return StateHistory(history.ids + (OBSTACLE_ID,), history.kinds + ("car",),
                        np.concatenate([history.states, state]), np.concatenate([history.sizes, box[None, 3:5]]),
                        np.concatenate([history.valid, np.ones((1, h), dtype=bool)]))


def stays_behind(target: np.ndarray, box: np.ndarray, ego_size: np.ndarray, max_decel_mps2: float) -> bool:
    """Whether the target trajectory (T, 4) never touches the standing ``box`` and ends where it can
    still stop before it at ``max_decel_mps2`` (a stop from speed may take longer than the horizon)."""
    ego = np.concatenate([target[:, :3], np.broadcast_to(ego_size, (len(target), 2))], axis=1)
    if boxes_overlap(ego, box[None]).any():
        return False
    along = np.array([np.cos(box[2]), np.sin(box[2])])
    gap = float((box[:2] - target[-1, :2]) @ along) - (box[3] + ego_size[0]) / 2.0
    return gap >= float(target[-1, 3]) ** 2 / (2.0 * max_decel_mps2)
