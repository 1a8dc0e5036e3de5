"""Route following with the Intelligent Driver Model, closed loop through the kinematic bicycle model.

The machinery here is shared by the ``idm`` planner (one proposal on the route centre line) and
the ``pdm`` planner (many proposals: lateral offsets x target speeds). Every proposal is stepped
through ``kinematics.step`` with two controllers, vectorised over proposals:

- lateral: the reference line starts at the ego's current lateral offset and direction and blends
  into the proposal's offset over ``BLEND_TIME_S`` of driving (a cubic Hermite curve: no jump, no
  kink), instead of jumping onto the line. Replanned every step, this steers with curvature
  ``6 (offset - d) / D^2 - 4 d' / D`` (D the blend length): a damped approach (damping 0.82) that
  settles within ~1.5 blend times. A Stanley-style tracker follows the reference: it steers
  along the reference's curvature (so it does not cut corners) plus a correction towards the
  approach heading ``-atan(error / L)``, ``curvature = kappa_ref + 4 (approach - heading error) / L``
  with ``L = TRACKING_TIME_S * v``. Linearised, the error obeys ``e'' + (4/L) e' + (4/L^2) e = 0``
  along the path: critically damped.
- longitudinal: IDM (Treiber et al. 2000) with the desired speed from the lane speed limits along
  the route (and the curvature), lowered ahead of a slower stretch so that the car brakes gently
  into it, behind every agent whose current box overlaps the proposal's corridor ahead of the
  ego; agents move at constant velocity along the path.

The route is handled in path coordinates on a window of it resampled every ``PATH_SPACING_M``:
``s`` the arc length along the route, ``d`` the signed lateral offset (positive to the left).

The step loop and the projections onto the window run compiled (``rollout_kernel``): numpy's
per-call overhead over 30 sequential steps was the whole cost of a plan.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from planner.kinematics import DEFAULT_LIMITS, BicycleLimits
from planner.plan import Plan
from planner.rules.rollout_kernel import (
    follow_kernel,
    limits_array,
    obstacle_frame,
    project_points,
    reference_table,
    window_profile,
)
from planner.rules.signal_stop import stop_array
from planner.scene import HORIZON_S, Scene
from sumo_scenarios.geometry import box_corners, wrap_angle
from sumo_scenarios.route import Polyline

IDM_HEADWAY_S = 1.5
IDM_MIN_GAP_M = 2.0
IDM_MAX_ACCEL_MPS2 = 1.5
IDM_COMFORT_DECEL_MPS2 = 2.0
IDM_EXPONENT = 4
IDM_MIN_DESIRED_SPEED_MPS = 0.1
"""Floor of the desired speed, so that (v / v0) stays finite."""
IDM_GAP_FLOOR_M = 0.1
"""Gaps are floored here: a smaller (or negative, i.e. overlapping) gap already means full braking."""

CURVE_LAT_ACCEL_MPS2 = 3.0
"""Lateral acceleration that sets the desired speed in a curve (comfortable, and below the yaw-rate
limit of 1 rad/s down to radii of 3 m)."""
LIMIT_PREVIEW_DECEL_MPS2 = 1.0
"""Deceleration of the desired-speed profile ahead of a lower limit. Gentler than IDM's b because
IDM's free-road term brakes only once v exceeds v0: at 1 m/s^2 it lags the profile by ~13 %."""

BLEND_TIME_S = 2.0
"""Driving time over which the reference line moves from the ego's offset to the proposal's."""
BLEND_MIN_M = 5.0
"""Blend length from standstill (a car cannot move sideways without driving)."""
TRACKING_TIME_S = 0.8
"""Tracker distance per speed: an error to the reference is 95 % gone after 2.4 L / v = 1.9 s."""
TRACKING_MIN_M = 2.0
"""Tracker distance at low speed: shorter would make the steering twitch at a few cm of offset."""
CURVATURE_SMOOTHING_M = 3.0
"""The path curvature is averaged over this length: polyline vertices would give spikes."""

PATH_SPACING_M = 1.0
PATH_BEHIND_M = 10.0
"""Route kept behind the ego, so that a projection just behind it is still on the window."""
PATH_AHEAD_MARGIN_M = 30.0
"""Route kept beyond the farthest reach within the horizon, for the leaders ahead of it."""

TRACKING_RADIUS_M = 3.0
"""How far beyond the longest possible step the ego is looked for from its last arc length."""

DEFAULT_LANE_WIDTH_M = 3.2

RULE_LIMITS = replace(DEFAULT_LIMITS, max_speed_mps=50.0)
"""The limits of the idm and pdm planners: the mid-size car's, with a top speed a motorway needs. At the
car's 30 m/s a rollout from an ego at 33 m/s (SUMO's own ramp example) dropped to 30 m/s in one step,
which the feasibility metric rightly refused."""

# What the compiled rollout (rollout_kernel.follow_kernel) reads of the constants above.
_IDM_PARAMETERS = np.array([IDM_MAX_ACCEL_MPS2, IDM_MIN_GAP_M, IDM_HEADWAY_S,
                            2.0 * np.sqrt(IDM_MAX_ACCEL_MPS2 * IDM_COMFORT_DECEL_MPS2), IDM_GAP_FLOOR_M,
                            float(IDM_EXPONENT), IDM_MIN_DESIRED_SPEED_MPS])
_CONTROL_PARAMETERS = np.array([TRACKING_TIME_S, TRACKING_MIN_M])


@dataclass(frozen=True)
class PathWindow:
    """A stretch of the route resampled every ``PATH_SPACING_M``; all arrays are (P, ...)."""

    s_m: np.ndarray = field(repr=False)  # (P,) arc length along the whole route
    xy: np.ndarray = field(repr=False)  # (P, 2)
    heading_rad: np.ndarray = field(repr=False)  # (P,) unwrapped, so that it interpolates
    curvature_1pm: np.ndarray = field(repr=False)  # (P,) left turns positive
    desired_speed_mps: np.ndarray = field(repr=False)  # (P,) speed limit, lowered ahead of slower stretches
    _seg_dir: np.ndarray = field(init=False, repr=False)  # (P-1, 2) unit direction of each segment
    _seg_len: np.ndarray = field(init=False, repr=False)  # (P-1,)

    def __post_init__(self):
        seg = np.diff(self.xy, axis=0)
        length = np.maximum(np.hypot(seg[:, 0], seg[:, 1]), 1e-12)
        object.__setattr__(self, "_seg_dir", seg / length[:, None])
        object.__setattr__(self, "_seg_len", length)

    def project(self, xy: np.ndarray, near_s_m=None, radius_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Arc length ``s`` and signed lateral offset ``d`` (left positive) of points (..., 2).

        With ``near_s_m`` (one per point) only the segments within ``radius_m`` of that arc length
        are searched: faster, and a point tracked along a route that comes back near itself (a
        U-turn) does not jump onto the other leg.
        """
        pts = np.asarray(xy, dtype=float)
        flat = np.ascontiguousarray(pts.reshape(-1, 2))
        if near_s_m is None:
            near, half = np.zeros(len(flat)), -1
        else:
            near = np.ascontiguousarray(np.broadcast_to(np.asarray(near_s_m, dtype=float).ravel(), (len(flat),)))
            half = int(np.ceil(radius_m / PATH_SPACING_M)) + 1
        s, d = project_points(flat, near, half, self.s_m, self.xy, self._seg_dir, self._seg_len, PATH_SPACING_M)
        return s.reshape(pts.shape[:-1]), d.reshape(pts.shape[:-1])


def path_window(route: Polyline, s_from_m: float, s_to_m: float) -> PathWindow:
    """The stretch [s_from, s_to] of a route (extended straight beyond its ends) as a PathWindow."""
    s = np.arange(s_from_m, s_to_m + PATH_SPACING_M, PATH_SPACING_M)
    # Central differences (smoother at the route's vertices than segment headings), the curvature
    # averaged over CURVATURE_SMOOTHING_M, the limit lowered in curves; the desired speed is the
    # highest from which every later limit is reachable at the preview deceleration:
    # v(s)^2 = min over s' >= s of (limit(s')^2 + 2 b (s' - s)); beyond the route's end the limit is
    # 0 (the known road ends with the route: stop there, do not guess on).
    width = max(1, round(CURVATURE_SMOOTHING_M / PATH_SPACING_M))
    xy = route.interpolate(s)
    heading, curvature, desired = window_profile(
        s, xy, route.s_m, route.speed_limit_mps, width, CURVE_LAT_ACCEL_MPS2, LIMIT_PREVIEW_DECEL_MPS2)
    return PathWindow(s, xy, heading, curvature, desired)


def window_around(
    route: Polyline, state: np.ndarray, horizon_s: float, limits: BicycleLimits
) -> tuple[PathWindow, float]:
    """The route window that an ego at ``state`` can use within the horizon, and the ego's arc length."""
    s_ego = float(route.project(state[:2]))
    reach = (state[3] + limits.max_accel_mps2 * horizon_s) * horizon_s
    reach = min(reach, limits.max_speed_mps * horizon_s)
    return path_window(route, s_ego - PATH_BEHIND_M, s_ego + reach + PATH_AHEAD_MARGIN_M), s_ego


@dataclass(frozen=True)
class PathObstacles:
    """The other agents in path coordinates: centre, rear and lateral extent of each box (A,)."""

    s_centre_m: np.ndarray
    s_rear_m: np.ndarray
    d_min_m: np.ndarray
    d_max_m: np.ndarray
    speed_along_mps: np.ndarray


def path_obstacles(window: PathWindow, boxes: np.ndarray, speeds_mps: np.ndarray) -> PathObstacles:
    """Project agent boxes (A, 5) with speeds (A,) onto the window; invalid (NaN) boxes must be dropped."""
    # Oncoming agents are treated as stopped: IDM has no notion of a negative leader speed.
    boxes = np.ascontiguousarray(boxes, dtype=float)
    return PathObstacles(*obstacle_frame(boxes, box_corners(boxes), np.ascontiguousarray(speeds_mps, dtype=float),
                                         window.s_m, window.xy, window._seg_dir, window._seg_len, window.heading_rad))


def scene_obstacles(scene: Scene, window: PathWindow) -> tuple[PathObstacles, np.ndarray]:
    """The agents present now in path coordinates, and their indices in ``scene.agents``."""
    valid = np.flatnonzero(scene.agents.valid[:, -1])
    boxes = scene.agents.boxes_now()[valid]
    return path_obstacles(window, boxes, scene.agents.states[valid, -1, 3]), valid


def follow_paths(
    window: PathWindow,
    state0: np.ndarray,
    offsets_m: np.ndarray,
    speed_fractions: np.ndarray,
    obstacles: PathObstacles,
    corridor_half_width_m: np.ndarray | float,
    ego_length_m: float,
    steps: int,
    dt_s: float,
    limits: BicycleLimits = DEFAULT_LIMITS,
    stop_s_m: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Closed-loop rollouts of N proposals from one ego state (4,).

    Proposal n blends from the ego's lateral offset into the centre line shifted by ``offsets_m[n]``
    at ``speed_fractions[n]`` of the desired speed, behind the agents whose lateral extent overlaps
    its corridor ``offset +- corridor_half_width`` and whose centre is ahead of the ego's now, and,
    where ``stop_s_m[n]`` is finite, behind a standing obstacle whose rear is at that arc length.
    Returns the states (N, T, 4) and the ego's arc length along the route (N, T + 1), from now to
    the last step.
    """
    offsets = np.asarray(offsets_m, dtype=float)
    fractions = np.asarray(speed_fractions, dtype=float)
    n = len(offsets)
    state = np.broadcast_to(np.asarray(state0, dtype=float), (n, 4)).copy()
    s_now, d = window.project(state[:, :2])
    half = np.broadcast_to(np.asarray(corridor_half_width_m, dtype=float), (n,))
    lo, hi = (offsets - half)[:, None], (offsets + half)[:, None]
    lateral = (obstacles.d_max_m >= lo) & (obstacles.d_min_m <= hi)
    followed = lateral & (obstacles.s_centre_m > s_now[:, None])  # (N, A)
    # Only agents that some proposal follows take part in the loop.
    leaders = np.flatnonzero(followed.any(axis=0))
    followed = followed[:, leaders]
    rear, leader_speed = obstacles.s_rear_m[leaders], obstacles.speed_along_mps[leaders]
    table = _reference_table(window, state[0], float(s_now[0]), float(d[0]), offsets, fractions)
    stops = np.full(n, np.inf) if stop_s_m is None else np.asarray(stop_s_m, dtype=float)
    half_search = int(np.ceil((TRACKING_RADIUS_M + limits.max_speed_mps * dt_s) / PATH_SPACING_M)) + 1
    return follow_kernel(
        table, window.s_m, window.xy, window._seg_dir, window._seg_len, PATH_SPACING_M, state, s_now, d,
        followed, rear, leader_speed, stops, float(ego_length_m), int(steps), float(dt_s), limits_array(limits),
        _IDM_PARAMETERS, _CONTROL_PARAMETERS, half_search)


def _reference_table(window: PathWindow, state0: np.ndarray, s0_m: float, d0_m: float,
                     offsets: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """Per proposal and window point (N, P, 4): reference offset, heading, curvature, desired speed.

    The reference is the cubic Hermite from the ego's offset ``d0`` and direction at ``s0`` to the
    proposal's offset with slope 0 at ``s0 + blend``, then the offset line; its slope turns the
    path heading and its curvature adds to the path's.
    """
    blend_m = max(float(state0[3]) * BLEND_TIME_S, BLEND_MIN_M)
    start_error = wrap_angle(state0[2] - np.interp(s0_m, window.s_m, window.heading_rad))
    tangent = blend_m * np.tan(np.clip(start_error, -1.0, 1.0))  # Hermite tangent: slope x length
    return reference_table(window.s_m, window.heading_rad, window.curvature_1pm, window.desired_speed_mps,
                           s0_m, blend_m, tangent, d0_m, offsets, fractions)


def route_lane_width_m(scene: Scene) -> float:
    """The narrowest lane width along the route (the corridor must fit the tightest lane)."""
    widths = [scene.roadmap.lanes[lid].width_m for lid in scene.route_lanes if lid in scene.roadmap.lanes]
    return min(widths) if widths else DEFAULT_LANE_WIDTH_M


class IDMPlanner:
    """Follows the route centre line with IDM behind the nearest agent in the lane ahead.

    The corridor is the route buffered by half a lane width: an agent whose box reaches into the
    ego's lane ahead is followed (and stopped behind when it stands), one in the next lane is not.
    A red (or, where it can still stop, amber) light on the route is a standing obstacle at its stop
    line (planner.rules.signal_stop).
    """

    name = "idm"

    def __init__(self, horizon_s: float = HORIZON_S, limits: BicycleLimits = RULE_LIMITS):
        self.horizon_s = horizon_s
        self.limits = limits

    def reset(self, scenario, recording) -> None:
        """Nothing to prepare: the route and the agents come with every scene."""

    def plan(self, scene: Scene) -> Plan:
        steps = round(self.horizon_s / scene.dt_s)
        window, s_ego = window_around(scene.route, scene.ego_now, self.horizon_s, self.limits)
        obstacles, _ = scene_obstacles(scene, window)
        states, _ = follow_paths(
            window, scene.ego_now, np.zeros(1), np.ones(1), obstacles,
            route_lane_width_m(scene) / 2.0, float(scene.ego_size[0]), steps, scene.dt_s, self.limits,
            stop_s_m=stop_array(scene, s_ego + float(scene.ego_size[0]) / 2.0, 1),
        )
        return Plan.single(states[0])
