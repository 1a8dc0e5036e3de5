"""Traffic rules the ego's executed motion is checked against: the speed limit of the lane it drives
on, the lane's direction (driving against it), and red lights (crossing a stop line on red).

The lane under the ego at a step is a drivable lane whose area holds the ego's centre: one of its
route's lanes if any, else the one whose direction is closest to the ego's motion there, so that on a
road with lanes both ways the ego is on the lane it drives along if any lane there goes its way. The
speed limit is that lane's (internal junction lanes included: SUMO sets lower limits on turns).
Driving direction is judged on normal lanes only: inside a junction, lanes of every movement cross,
and a car on its way through one is on some lane's area whatever it does. Speeds are the distances
moved over each step (bridge.kinematic_metrics).
"""

from __future__ import annotations

import functools

import numpy as np
import shapely

from sumo_scenarios.roadmap import RoadMap

SPEEDING_TOLERANCE_MPS = 0.5
"""Speed above a lane's limit that is not yet speeding (the rounding of logged speeds, and SUMO's
own drivers, who keep within a few tenths of their desired speed)."""
WRONG_WAY_WINDOW_S = 1.0
WRONG_WAY_MIN_M = 2.0
"""Driving against the lane for at least this far within WRONG_WAY_WINDOW_S is driving the wrong way
(nuPlan's driving-direction compliance: 2 m in 1 s halves its score, 6 m zeroes it)."""
MOVING_STEP_M = 0.01
"""Steps shorter than this have no direction of motion: the heading stands for it."""
RED_STATES = frozenset("ru")
"""SUMO's link states that forbid entering: red, and red-amber (about to turn green)."""


@functools.lru_cache(maxsize=16)
def _lane_areas(roadmap: RoadMap) -> tuple[tuple[str, ...], shapely.STRtree, np.ndarray]:
    """The drivable lanes' ids, a tree of their areas, and their centre lines (built once per map)."""
    lanes = roadmap.drivable_lanes()
    tree = shapely.STRtree([lane.polygon() for lane in lanes])
    lines = np.array([shapely.LineString(lane.shape) for lane in lanes], dtype=object)
    return tuple(lane.id for lane in lanes), tree, lines


def lanes_under(roadmap: RoadMap, xy: np.ndarray, direction_rad: np.ndarray, prefer: tuple[str, ...] = (),
                internal: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For points (S, 2) moving along ``direction_rad`` (S,): the index into ``roadmap.drivable_lanes()``
    of the lane under each (-1 where none), the cosine between the motion and that lane's direction
    (NaN where none), and whether an internal junction lane holds the point. Lanes in ``prefer`` (the
    route) come first; ``internal=False`` leaves internal lanes out of the choice."""
    ids, tree, lines = _lane_areas(roadmap)
    lane = np.full(len(xy), -1)
    align = np.full(len(xy), np.nan)
    in_junction = np.zeros(len(xy), dtype=bool)
    if not len(ids) or not len(xy):
        return lane, align, in_junction
    points = shapely.points(xy)
    point_idx, lane_idx = tree.query(points, predicate="within")
    is_internal = np.array([roadmap.lanes[ids[i]].internal for i in lane_idx], dtype=bool)
    in_junction[point_idx[is_internal]] = True
    if not internal:
        point_idx, lane_idx = point_idx[~is_internal], lane_idx[~is_internal]
    if not len(point_idx):
        return lane, align, in_junction
    line = lines[lane_idx]
    s = shapely.line_locate_point(line, points[point_idx])
    ahead = shapely.get_coordinates(shapely.line_interpolate_point(line, s + 0.5))
    behind = shapely.get_coordinates(shapely.line_interpolate_point(line, s - 0.5))
    lane_dir = np.arctan2(ahead[:, 1] - behind[:, 1], ahead[:, 0] - behind[:, 0])
    cos = np.cos(lane_dir - direction_rad[point_idx])
    preferred = np.array([ids[i] in prefer for i in lane_idx], dtype=bool)
    order = np.lexsort((-cos, ~preferred, point_idx))  # per point, route lanes first, then the best aligned
    first = np.concatenate([[True], np.diff(point_idx[order]) != 0])
    best = order[first]
    lane[point_idx[best]] = lane_idx[best]
    align[point_idx[best]] = cos[best]
    return lane, align, in_junction


def _step_geometry(states: np.ndarray, dt_s: float):
    """Per step (S-1,): the end point, the direction of motion, the distance moved and the speed."""
    disp = np.diff(states[:, :2], axis=0)
    step = np.hypot(disp[:, 0], disp[:, 1])
    direction = np.where(step >= MOVING_STEP_M, np.arctan2(disp[:, 1], disp[:, 0]), states[1:, 2])
    return states[1:, :2], direction, step, step / dt_s


def speed_limit_compliance(states: np.ndarray, dt_s: float, roadmap: RoadMap, route_lanes: tuple[str, ...] = ()) -> dict:
    """``speeding`` (faster than the lane's limit plus SPEEDING_TOLERANCE_MPS at some step) and
    ``overspeed_max_mps`` (the largest excess over a limit, 0 when never above one), from states (S, 4)
    driven along ``route_lanes``."""
    end, direction, _, speed = _step_geometry(states, dt_s)
    lane, _, _ = lanes_under(roadmap, end, direction, prefer=route_lanes)
    limits = np.array([ln.speed_limit_mps for ln in roadmap.drivable_lanes()] + [np.inf])
    excess = speed - limits[lane]  # lane -1: no lane, no limit (inf)
    worst = float(max(excess.max(initial=0.0), 0.0))
    return {"speeding": bool(worst > SPEEDING_TOLERANCE_MPS), "overspeed_max_mps": worst}


def driving_direction_compliance(states: np.ndarray, dt_s: float, roadmap: RoadMap) -> dict:
    """``wrong_way`` (at least WRONG_WAY_MIN_M driven against the lane within WRONG_WAY_WINDOW_S) and
    ``wrong_way_max_m`` (the most driven against a lane within such a window), from states (S, 4).
    Steps inside a junction (on an internal lane's area) are not judged."""
    end, direction, step, _ = _step_geometry(states, dt_s)
    _, align, in_junction = lanes_under(roadmap, end, direction, internal=False)
    against = np.where(in_junction, 0.0, step * np.clip(-np.nan_to_num(align, nan=0.0), 0.0, None))
    window = max(1, int(round(WRONG_WAY_WINDOW_S / dt_s)))
    sums = np.convolve(against, np.ones(window), mode="full")[: len(against)] if len(against) else against
    worst = float(sums.max(initial=0.0))
    return {"wrong_way": bool(worst >= WRONG_WAY_MIN_M), "wrong_way_max_m": worst}


def red_light_crossings(front_s_m: np.ndarray, stop_s_m: np.ndarray, red: np.ndarray) -> list[tuple[int, int]]:
    """(step, stop line) of every crossing of a stop line on red: the ego's front, at arc length
    ``front_s_m`` (S,) along its route, passes a stop line at ``stop_s_m`` (L,) between step k-1 and
    step k while ``red`` (S, L) holds for that line at step k-1 (the light it drove into)."""
    if len(front_s_m) < 2 or not len(stop_s_m):
        return []
    before = front_s_m[:-1, None] < stop_s_m[None, :]
    after = front_s_m[1:, None] >= stop_s_m[None, :]
    k, line = np.nonzero(before & after & red[:-1])
    return [(int(a) + 1, int(b)) for a, b in zip(k, line, strict=True)]
