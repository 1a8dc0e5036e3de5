"""Stop candidates: braking along the route, always on the learned planner's menu.

TNT's candidates go to targets and the motion head does not reach a target that asks for hard
braking at speed (issue 10 measured endpoints 14 m past targets 0-3 m ahead at 8 m/s), so a learned
planner could not choose to stop for a standing car. These candidates add that choice: each follows
the route centre line (blending in from the ego's offset, as ``idm.follow_paths`` does) behind the
agents in its lane, and stops behind a standing point: the rear of the first agent on the route
ahead, and the points where braking from the current speed at each of ``STOP_DECELS_MPS2`` ends.
They are scored by the reward and constraint heads like every other candidate.
"""

from __future__ import annotations

import numpy as np

from planner.kinematics import DEFAULT_LIMITS, BicycleLimits
from planner.rules.idm import (
    IDM_MIN_GAP_M,
    follow_paths,
    route_lane_width_m,
    scene_obstacles,
    window_around,
)
from planner.scene import Scene

STOP_DECELS_MPS2 = (1.5, 3.0, 5.0)
"""Gentle, firm and hard braking (the bicycle's limit is 6 m/s^2)."""


def stop_candidates(scene: Scene, steps: int, decels_mps2: tuple[float, ...] = STOP_DECELS_MPS2,
                    limits: BicycleLimits = DEFAULT_LIMITS, follow: bool = False) -> np.ndarray:
    """Trajectories (1 + len(decels), T, 4) in the map frame: stop behind the first agent ahead on
    the route (or, with none, at the end of the longest braking), then stop at each deceleration.
    ``follow`` puts first one more (2 + len(decels) in all) that stops for nothing: IDM along the route behind the agents in
    its lane at the route's desired speed (pdm's centre proposal), a candidate that keeps moving on
    the road where the motion candidates leave it."""
    horizon_s = steps * scene.dt_s
    window, s_ego = window_around(scene.route, scene.ego_now, horizon_s, limits)
    obstacles, _ = scene_obstacles(scene, window)
    half_width = route_lane_width_m(scene) / 2.0
    length = float(scene.ego_size[0])
    speed = max(float(scene.ego_now[3]), 0.0)
    front = s_ego + length / 2.0
    braking = front + IDM_MIN_GAP_M + speed**2 / (2.0 * np.asarray(decels_mps2, dtype=float))
    in_lane = ((obstacles.d_max_m >= -half_width) & (obstacles.d_min_m <= half_width)
               & (obstacles.s_centre_m > s_ego))
    first = obstacles.s_rear_m[in_lane].min() if in_lane.any() else braking.max()
    stop_s = np.concatenate([[np.inf] if follow else [], [first], braking])
    n = len(stop_s)
    states, _ = follow_paths(window, scene.ego_now, np.zeros(n), np.ones(n), obstacles, half_width, length,
                             steps, scene.dt_s, limits, stop_s_m=stop_s)
    return states
