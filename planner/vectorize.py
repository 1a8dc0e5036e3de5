"""Scene -> model input: one flat list of vectors in the ego frame, and the target candidates.

One function, ``vectorize``, serves training (scenes cut from a log) and closed loop (scenes from
SUMO state), so that the model cannot tell them apart. Numpy only: torch conversion happens in the
dataset and in the learned planner.

A vector is one pair of consecutive polyline points (VectorNet): ``[xs, ys, xe, ye, attributes...]``
in the ego frame (ego at the origin, heading +x), with the index of its polyline kept beside it in
an integer array (an arbitrary integer is no feature for the network). Polylines, in order: the ego's
1 s history (always polyline 0), the other agents' histories, then the map segments within
``map_radius_m`` of the ego, nearest first, then (``signal_features``) one vector per traffic-light
link within that radius: its stop line's last 2 m along the approach lane, with the link's state
(stop: red, amber or red-amber; go: green) and the time to its next switch. A dataset without
signals gives no such vectors, and the signal columns of every other vector are 0.

The map polylines (lane centre lines, lane boundaries, crossings) are resampled and split into
segments once per RoadMap (cached); per step only the selection by radius and the transform to the
ego frame happen. Target candidates (TNT) are points every ``target_spacing_m`` along the ego's
route and the lanes that branch off it, prepared once per route.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from planner.kinematics import DEFAULT_LIMITS, BicycleLimits
from planner.scene import DT_S, HISTORY_S, HORIZON_S, SCENE_RADIUS_M, STOP_STATES, Scene
from planner.stops import STOP_DECELS_MPS2, stop_candidates
from sumo_scenarios.geometry import wrap_angle
from sumo_scenarios.log import KINDS
from sumo_scenarios.roadmap import Lane, RoadMap
from sumo_scenarios.route import Polyline

# Columns of a vector. Agents fill speed, time, size and heading; map vectors the speed limit, the
# lane width, their own direction and the on-route flag.
X0, Y0, X1, Y1, SPEED, SPEED_LIMIT, TIME, LENGTH, WIDTH, COS, SIN, ON_ROUTE = range(12)
KIND_NAMES = ("ego", *KINDS)
POLYLINE_TYPES = ("agent", "lane_centre", "lane_boundary", "crossing", "signal")
KIND_COLUMN = 12
TYPE_COLUMN = KIND_COLUMN + len(KIND_NAMES)
AGENT, LANE_CENTRE, LANE_BOUNDARY, CROSSING, SIGNAL = range(len(POLYLINE_TYPES))
LEGACY_NUM_FEATURES = TYPE_COLUMN + SIGNAL
"""The columns of checkpoints written before signals: up to the crossing type."""
SIGNAL_STOP, SIGNAL_GO, SIGNAL_SWITCH = range(TYPE_COLUMN + len(POLYLINE_TYPES), TYPE_COLUMN + len(POLYLINE_TYPES) + 3)
NUM_FEATURES = SIGNAL_SWITCH + 1
SIGNAL_SWITCH_SCALE_S = 10.0
SIGNAL_SWITCH_MAX_S = 30.0
"""The time to a link's next switch enters in units of 10 s, capped at 30 s (and where unknown)."""
SIGNAL_LINE_M = 2.0
MAX_SIGNAL_LINKS = 32

VECTOR_SPACING_M = 2.0
"""Map polylines are resampled at this spacing (VectorNet samples key points at equal distances)."""
MAX_SEGMENT_VECTORS = 20
"""A map polyline is cut into segments of at most this many vectors (40 m), so that a long lane does
not reach far outside the radius and the radius query on segment centroids stays meaningful."""
MAX_MAP_POLYLINES = 256
"""Cap on map segments per scene (nearest first): a dense junction holds about 100 within 60 m."""
TARGET_SPACING_M = 1.0
TARGET_BEHIND_M = 2.0
"""Candidates this far behind the ego along the route, so that stopping (and a little creep back
from projection error) is representable."""
TARGET_MARGIN_M = 5.0
BRANCH_LENGTH_M = 120.0
"""How far candidates follow a lane that branches off the route: beyond the reach at 30 m/s; 0: no
candidates off the route."""
CONTROL_WINDOW_STEPS = 2
"""The ego's current acceleration and yaw rate are differences over its last 2 steps (0.2 s): one
step of a recorded track is noisy, more lags behind a change."""


@dataclass(frozen=True)
class VectorizeConfig:
    """How a scene becomes vectors. Part of the dataset cache key and of every checkpoint."""

    history_steps: int = int(round(HISTORY_S / DT_S)) + 1  # 1 s at 10 Hz: 11 states, 10 vectors
    horizon_s: float = HORIZON_S
    map_radius_m: float = SCENE_RADIUS_M
    vector_spacing_m: float = VECTOR_SPACING_M
    max_segment_vectors: int = MAX_SEGMENT_VECTORS
    max_map_polylines: int = MAX_MAP_POLYLINES
    target_spacing_m: float = TARGET_SPACING_M
    target_behind_m: float = TARGET_BEHIND_M
    target_margin_m: float = TARGET_MARGIN_M
    target_accel_mps2: float = DEFAULT_LIMITS.max_accel_mps2
    branch_length_m: float = BRANCH_LENGTH_M
    stop_decels_mps2: tuple[float, ...] = STOP_DECELS_MPS2  # planner.stops; () adds no stop candidates
    follow_candidate: bool = False  # planner.stops: also one that follows the route without stopping
    signal_features: bool = True  # traffic-light vectors and columns; False: the columns before signals

    def __post_init__(self):
        if self.history_steps < 1 or self.max_segment_vectors < 1 or self.max_map_polylines < 0:
            raise ValueError(f"bad VectorizeConfig: {self}")
        for name in ("horizon_s", "map_radius_m", "vector_spacing_m", "target_spacing_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"VectorizeConfig.{name} must be positive, got {getattr(self, name)}")
        object.__setattr__(self, "stop_decels_mps2", tuple(float(a) for a in self.stop_decels_mps2))
        if not all(a > 0 for a in self.stop_decels_mps2):
            raise ValueError(f"VectorizeConfig.stop_decels_mps2 must be positive, got {self.stop_decels_mps2}")

    @property
    def horizon_steps(self) -> int:
        return int(round(self.horizon_s / DT_S))

    @property
    def num_features(self) -> int:
        return NUM_FEATURES if self.signal_features else LEGACY_NUM_FEATURES

    def reach_m(self, speed_mps: float) -> float:
        """How far ahead a target can lie: v T + a T^2 / 2 + margin."""
        t = self.horizon_s
        return max(speed_mps, 0.0) * t + 0.5 * self.target_accel_mps2 * t * t + self.target_margin_m


@dataclass(frozen=True, eq=False)
class SceneVectors:
    """The model input of one scene. ``ego_pose`` ``[x, y, heading]`` (map frame) defines the ego frame."""

    vectors: np.ndarray = field(repr=False)  # (V, config.num_features) float32, ego frame
    polyline: np.ndarray = field(repr=False)  # (V,) int64, polyline index of each vector, sorted
    polyline_ids: tuple[str, ...] = field(repr=False)  # (P,) agent ids, then map segment ids
    polyline_types: np.ndarray = field(repr=False)  # (P,) int64, index into POLYLINE_TYPES
    targets: np.ndarray = field(repr=False)  # (K, 2) float32 target candidates, ego frame
    ego_pose: np.ndarray = field(repr=False)  # (3,) float64
    ego_speed_mps: float
    ego_accel_mps2: float = 0.0  # the ego's current controls, from its history (current_controls)
    ego_yaw_rate_radps: float = 0.0
    stops: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 4), np.float32), repr=False)
    # (S, T, 4) float32 stop candidates (planner.stops), ego frame

    @property
    def num_polylines(self) -> int:
        return len(self.polyline_ids)


# ----------------------------------------------------------------------------------------- frames

def to_ego_frame(xy: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Points (..., 2) from the map frame into the frame of ``pose`` ``[x, y, heading]``."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    d = np.asarray(xy, dtype=float) - pose[:2]
    return np.stack([d[..., 0] * c + d[..., 1] * s, -d[..., 0] * s + d[..., 1] * c], axis=-1)


def states_to_map_frame(states: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """States (..., 4) ``[x, y, heading, speed]`` from the frame of ``pose`` into the map frame."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    st = np.asarray(states, dtype=float)
    out = st.copy()
    out[..., 0] = pose[0] + st[..., 0] * c - st[..., 1] * s
    out[..., 1] = pose[1] + st[..., 0] * s + st[..., 1] * c
    out[..., 2] = st[..., 2] + pose[2]
    return out


def states_to_ego_frame(states: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """States (..., 4) from the map frame into the frame of ``pose``, headings wrapped to [-pi, pi)."""
    out = np.array(states, dtype=float, copy=True)
    out[..., :2] = to_ego_frame(out[..., :2], pose)
    out[..., 2] = wrap_angle(out[..., 2] - pose[2])
    return out


def trajectory_to_ego_frame(states: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """A trajectory (T, 4) in the frame of ``pose``: its first heading wrapped to [-pi, pi) and the
    rest continuous from it, as the bicycle rollout produces them (a map heading jumps by 2 pi where
    it crosses +-pi, which a heading loss would read as a full turn)."""
    out = states_to_ego_frame(states, pose)
    out[..., 2] = np.unwrap(out[..., 2], axis=-1)
    return out


def current_controls(states: np.ndarray, valid: np.ndarray, dt_s: float,
                     limits: BicycleLimits = DEFAULT_LIMITS) -> tuple[float, float]:
    """The acceleration (m/s^2) and yaw rate (rad/s) a history (H, 4) ends with: differences over
    its last ``CONTROL_WINDOW_STEPS`` valid steps, clipped to the vehicle's limits; 0 without them."""
    k = CONTROL_WINDOW_STEPS
    if len(states) <= k or not valid[-k - 1:].all():
        return 0.0, 0.0
    accel = (states[-1, 3] - states[-k - 1, 3]) / (k * dt_s)
    yaw_rate = float(wrap_angle(states[-1, 2] - states[-k - 1, 2])) / (k * dt_s)
    return (float(np.clip(accel, -limits.max_decel_mps2, limits.max_accel_mps2)),
            float(np.clip(yaw_rate, -limits.max_yaw_rate_radps, limits.max_yaw_rate_radps)))


# ------------------------------------------------------------------------------ static map part

@dataclass(frozen=True, eq=False)
class MapFeatures:
    """The map polylines of a RoadMap cut into segments, in the map frame, computed once."""

    starts: np.ndarray  # (Vm, 2)
    ends: np.ndarray  # (Vm, 2)
    attrs: np.ndarray  # (Vm, NUM_FEATURES) with the coordinate and on-route columns left 0
    first: np.ndarray  # (S,) index of each segment's first vector
    count: np.ndarray  # (S,) vectors per segment
    centroids: np.ndarray  # (S, 2)
    ids: np.ndarray  # (S,) str, "centre:<lane>#k", "boundary:<edge>:<i>#k", "crossing:<lane>#k"
    types: np.ndarray  # (S,) int64
    route_keys: np.ndarray  # (S,) str: the lane (centre, crossing) or edge (boundary) it belongs to


def _resample(points: np.ndarray, spacing_m: float) -> np.ndarray:
    """Points at equal arc-length spacing (at most ``spacing_m``) from the first to the last."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(1, int(math.ceil(s[-1] / spacing_m)))
    grid = np.linspace(0.0, s[-1], n + 1)
    return np.stack([np.interp(grid, s, points[:, 0]), np.interp(grid, s, points[:, 1])], axis=1)


def _edge_boundaries(lanes: list[Lane]) -> list[np.ndarray]:
    """The lane boundaries of one edge: the right border of lane 0 and the left border of each lane
    (lane i's left border is lane i+1's right border, so each is kept once)."""
    lanes = sorted(lanes, key=lambda ln: ln.index)
    lines = [lanes[0].boundaries()[1]]
    lines += [ln.boundaries()[0] for ln in lanes]
    return [ln for ln in lines if len(ln) >= 2]


def _map_polylines(roadmap: RoadMap) -> list[tuple[str, str, int, np.ndarray, float, float]]:
    """(id, route key, type, points, speed limit, width) of every map polyline, in a fixed order."""
    out = []
    edges: dict[str, list[Lane]] = {}
    for lane in sorted(roadmap.lanes.values(), key=lambda ln: ln.id):
        if lane.drivable:
            out.append((f"centre:{lane.id}", lane.id, LANE_CENTRE, lane.shape, lane.speed_limit_mps, lane.width_m))
            if not lane.internal:
                edges.setdefault(lane.edge_id, []).append(lane)
        elif lane.function == "crossing":
            out.append((f"crossing:{lane.id}", lane.id, CROSSING, lane.shape, lane.speed_limit_mps, lane.width_m))
    for edge_id in sorted(edges):
        lanes = edges[edge_id]
        limit = max(ln.speed_limit_mps for ln in lanes)
        for i, line in enumerate(_edge_boundaries(lanes)):
            out.append((f"boundary:{edge_id}:{i}", edge_id, LANE_BOUNDARY, line, limit, 0.0))
    return out


@functools.lru_cache(maxsize=16)
def map_features(roadmap: RoadMap, spacing_m: float, max_vectors: int) -> MapFeatures:
    """The map polylines of ``roadmap`` as segments, computed once per RoadMap (cached by identity)."""
    starts, ends, attrs, first, count, centroids, ids, types, keys = [], [], [], [], [], [], [], [], []
    n_vec = 0
    for pid, key, ptype, points, limit, width in _map_polylines(roadmap):
        pts = _resample(np.asarray(points, dtype=float), spacing_m)
        n_seg = int(math.ceil((len(pts) - 1) / max_vectors))
        for k in range(n_seg):
            p = pts[k * max_vectors: (k + 1) * max_vectors + 1]
            a = np.zeros((len(p) - 1, NUM_FEATURES))
            d = np.diff(p, axis=0)
            norm = np.maximum(np.linalg.norm(d, axis=1), 1e-9)
            a[:, SPEED_LIMIT] = limit
            a[:, WIDTH] = width
            a[:, COS] = d[:, 0] / norm
            a[:, SIN] = d[:, 1] / norm
            a[:, TYPE_COLUMN + ptype] = 1.0
            starts.append(p[:-1])
            ends.append(p[1:])
            attrs.append(a)
            first.append(n_vec)
            count.append(len(p) - 1)
            n_vec += len(p) - 1
            centroids.append(p.mean(axis=0))
            ids.append(f"{pid}#{k}")
            types.append(ptype)
            keys.append(key)
    if not ids:
        empty2 = np.zeros((0, 2))
        return MapFeatures(empty2, empty2, np.zeros((0, NUM_FEATURES)), np.zeros(0, np.int64), np.zeros(0, np.int64),
                           empty2, np.zeros(0, str), np.zeros(0, np.int64), np.zeros(0, str))
    return MapFeatures(np.concatenate(starts), np.concatenate(ends), np.concatenate(attrs),
                       np.asarray(first, np.int64), np.asarray(count, np.int64), np.asarray(centroids),
                       np.asarray(ids), np.asarray(types, np.int64), np.asarray(keys))



@functools.lru_cache(maxsize=256)
def route_flags(roadmap: RoadMap, spacing_m: float, max_vectors: int, route_lanes: tuple[str, ...]) -> np.ndarray:
    """(S,) 1.0 for segments of the route's lanes (centre lines) or of its edges (boundaries)."""
    feats = map_features(roadmap, spacing_m, max_vectors)
    edges = {roadmap.lanes[lid].edge_id for lid in route_lanes if lid in roadmap.lanes}
    lanes = set(route_lanes)
    return np.array([(k in edges) if t == LANE_BOUNDARY else (k in lanes)
                     for k, t in zip(feats.route_keys.tolist(), feats.types.tolist(), strict=True)], dtype=float)



# ------------------------------------------------------------------------------ target candidates

@dataclass(frozen=True, eq=False)
class RouteTargets:
    """Candidate points (K, 2) in the map frame along a route and its branches, each with ``s_m``:
    its arc length along the route (a branch point: where it leaves the route plus its distance)."""

    xy: np.ndarray
    s_m: np.ndarray


def _lane_points(lane: Lane, spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
    seg = np.linalg.norm(np.diff(lane.shape, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    grid = np.arange(0.0, s[-1] + 1e-9, spacing_m)
    xy = np.stack([np.interp(grid, s, lane.shape[:, 0]), np.interp(grid, s, lane.shape[:, 1])], axis=1)
    return xy, grid


@functools.lru_cache(maxsize=256)
def route_targets(roadmap: RoadMap, route_lanes: tuple[str, ...], spacing_m: float,
                  branch_length_m: float) -> RouteTargets:
    """The candidate points of a route, computed once per (RoadMap, route)."""
    lanes = [roadmap.lanes[lid] for lid in route_lanes]
    xy = np.concatenate([ln.shape for ln in lanes])
    route = Polyline.from_points(xy)
    grid = np.arange(0.0, route.length_m + 1e-9, spacing_m)
    pts, ss = [route.interpolate(grid)], [grid]
    if branch_length_m <= 0:
        return RouteTargets(pts[0], grid)
    # Arc length at the end of each route lane: the lane lengths plus the joins between lanes.
    joins = [0.0] + [float(np.linalg.norm(lanes[i].shape[0] - lanes[i - 1].shape[-1])) for i in range(1, len(lanes))]
    lane_end = np.cumsum([ln.length_m + j for ln, j in zip(lanes, joins, strict=True)])
    on_route = set(route_lanes)
    for i, lane in enumerate(lanes):
        nxt = route_lanes[i + 1] if i + 1 < len(route_lanes) else None
        stack = [(succ, float(lane_end[i])) for succ in lane.successors if succ != nxt]
        seen: set[str] = set()
        while stack:
            lid, s0 = stack.pop()
            branch = roadmap.lanes.get(lid)
            if branch is None or lid in seen or lid in on_route or not branch.drivable:
                continue
            seen.add(lid)
            p, s = _lane_points(branch, spacing_m)
            pts.append(p)
            ss.append(s0 + s)
            s_end = s0 + branch.length_m
            if s_end - lane_end[i] < branch_length_m:
                stack += [(succ, s_end) for succ in branch.successors]
    return RouteTargets(np.concatenate(pts), np.concatenate(ss))



def target_candidates(scene: Scene, config: VectorizeConfig) -> np.ndarray:
    """Candidate targets (K, 2) in the map frame: route and branch points from ``target_behind_m``
    behind the ego to the reach of the horizon ahead of it; the ego's own position when none."""
    cand = route_targets(scene.roadmap, tuple(scene.route_lanes), config.target_spacing_m, config.branch_length_m)
    s_ego = float(scene.route.project(scene.ego_now[:2]))
    reach = config.reach_m(float(scene.ego_now[3]))
    keep = (cand.s_m >= s_ego - config.target_behind_m) & (cand.s_m <= s_ego + reach)
    xy = cand.xy[keep]
    return xy if len(xy) else scene.ego_now[None, :2].copy()


# ------------------------------------------------------------------------------------ vectorize

def _agent_vectors(states: np.ndarray, valid: np.ndarray, sizes: np.ndarray, kinds: list[int],
                   dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Vectors (map frame coordinates) and polyline index of agent histories (A, H, 4).

    One vector per pair of consecutive valid states; an agent with a single valid state (it just
    appeared) gets one zero-length vector at its position, so that every agent has a polyline.
    """
    a, h = valid.shape
    if h == 1:
        pair = valid.copy()
        s0, s1 = states, states
    else:
        pair = valid[:, :-1] & valid[:, 1:]
        s0, s1 = states[:, :-1], states[:, 1:]
        lonely = ~pair.any(axis=1)
        pair[lonely, -1] = True
        s0 = s0.copy()
        s0[lonely, -1] = states[lonely, -1]
        s1 = s1.copy()
        s1[lonely, -1] = states[lonely, -1]
    n_pairs = pair.shape[1]
    feats = np.zeros((a, n_pairs, NUM_FEATURES))
    feats[..., X0:Y0 + 1] = s0[..., :2]
    feats[..., X1:Y1 + 1] = s1[..., :2]
    feats[..., SPEED] = s1[..., 3]
    feats[..., TIME] = -dt_s * np.arange(n_pairs - 1, -1, -1)
    feats[..., LENGTH] = sizes[:, None, 0]
    feats[..., WIDTH] = sizes[:, None, 1]
    feats[..., COS] = s1[..., 2]  # heading for now; turned into cos/sin in the ego frame below
    feats[np.arange(a), :, KIND_COLUMN + np.asarray(kinds, dtype=int)] = 1.0
    feats[..., TYPE_COLUMN + AGENT] = 1.0
    idx = np.broadcast_to(np.arange(a)[:, None], pair.shape)
    return feats[pair], idx[pair]


def _signal_vectors(scene: Scene, radius_m: float) -> tuple[np.ndarray, tuple[str, ...]]:
    """Map-frame vectors (L, NUM_FEATURES) of the traffic-light links within ``radius_m`` of the ego,
    nearest first (at most ``MAX_SIGNAL_LINKS``), and their polyline ids."""
    sig = scene.signals
    d2 = ((sig.stop_xy - scene.ego_now[:2]) ** 2).sum(axis=1)
    sel = np.flatnonzero(d2 <= radius_m ** 2)
    sel = sel[np.argsort(d2[sel], kind="stable")][:MAX_SIGNAL_LINKS]
    out = np.zeros((len(sel), NUM_FEATURES))
    on_route = set(sig.on_route(tuple(scene.route_lanes)).tolist())
    for row, i in enumerate(sel):
        shape = np.asarray(scene.roadmap.lanes[sig.from_lanes[i]].shape, dtype=float)
        direction = shape[-1] - shape[-2]
        direction /= max(float(np.linalg.norm(direction)), 1e-9)
        out[row, X0:Y0 + 1] = sig.stop_xy[i] - SIGNAL_LINE_M * direction
        out[row, X1:Y1 + 1] = sig.stop_xy[i]
        out[row, COS], out[row, SIN] = direction
        out[row, ON_ROUTE] = float(i in on_route)
        out[row, TYPE_COLUMN + SIGNAL] = 1.0
        out[row, SIGNAL_STOP] = float(sig.states[i] in STOP_STATES)
        out[row, SIGNAL_GO] = float(sig.states[i] in "gGs")
        switch = float(sig.time_to_switch_s[i])
        out[row, SIGNAL_SWITCH] = min(switch if np.isfinite(switch) else SIGNAL_SWITCH_MAX_S,
                                      SIGNAL_SWITCH_MAX_S) / SIGNAL_SWITCH_SCALE_S
    return out, tuple(f"signal:{sig.tls_ids[i]}:{i}" for i in sel)


def vectorize(scene: Scene, config: VectorizeConfig = VectorizeConfig()) -> SceneVectors:
    """The model input of ``scene``: its agents and nearby map as vectors in the ego frame, and the
    target candidates."""
    pose = scene.ego_now[:3].astype(float)
    h = config.history_steps
    ag = scene.agents
    states = np.concatenate([scene.ego_states[None, -h:], ag.states[:, -h:]], axis=0)
    valid = np.concatenate([scene.ego_valid[None, -h:], ag.valid[:, -h:]], axis=0)
    sizes = np.concatenate([scene.ego_size[None], ag.sizes], axis=0)
    kinds = [0] + [KIND_NAMES.index(k) if k in KIND_NAMES else KIND_NAMES.index("car") for k in ag.kinds]
    agent_feats, agent_idx = _agent_vectors(states, valid, sizes, kinds, scene.dt_s)

    feats = map_features(scene.roadmap, config.vector_spacing_m, config.max_segment_vectors)
    d2 = ((feats.centroids - pose[:2]) ** 2).sum(axis=1)
    sel = np.flatnonzero(d2 <= config.map_radius_m ** 2)
    sel = sel[np.argsort(d2[sel], kind="stable")][: config.max_map_polylines]
    counts = feats.count[sel]
    # Indices of the selected segments' vectors, without a Python loop over segments.
    offsets = np.repeat(feats.first[sel] - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
    vec = offsets + np.arange(int(counts.sum()))
    map_attrs = feats.attrs[vec].copy()
    map_attrs[:, X0:Y0 + 1] = feats.starts[vec]
    map_attrs[:, X1:Y1 + 1] = feats.ends[vec]
    map_attrs[:, ON_ROUTE] = np.repeat(
        route_flags(scene.roadmap, config.vector_spacing_m, config.max_segment_vectors, tuple(scene.route_lanes))[sel],
        counts)
    n_agents = len(states)
    map_idx = n_agents + np.repeat(np.arange(len(sel)), counts)
    signal_attrs, signal_ids = (_signal_vectors(scene, config.map_radius_m) if config.signal_features
                                else (np.zeros((0, NUM_FEATURES)), ()))
    signal_idx = n_agents + len(sel) + np.arange(len(signal_ids))

    vectors = np.concatenate([agent_feats, map_attrs, signal_attrs], axis=0)
    vectors[:, X0:Y0 + 1] = to_ego_frame(vectors[:, X0:Y0 + 1], pose)
    vectors[:, X1:Y1 + 1] = to_ego_frame(vectors[:, X1:Y1 + 1], pose)
    n_agent_vec = len(agent_feats)
    heading = vectors[:n_agent_vec, COS] - pose[2]
    vectors[:n_agent_vec, COS] = np.cos(heading)
    vectors[:n_agent_vec, SIN] = np.sin(heading)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    mc, ms = vectors[n_agent_vec:, COS].copy(), vectors[n_agent_vec:, SIN].copy()
    vectors[n_agent_vec:, COS] = mc * c + ms * s
    vectors[n_agent_vec:, SIN] = -mc * s + ms * c

    ids = (scene.ego_id, *ag.ids, *feats.ids[sel].tolist(), *signal_ids)
    types = np.concatenate([np.full(n_agents, AGENT), feats.types[sel], np.full(len(signal_ids), SIGNAL)]).astype(np.int64)
    targets = to_ego_frame(target_candidates(scene, config), pose)
    accel, yaw_rate = current_controls(scene.ego_states, scene.ego_valid, scene.dt_s)
    steps = config.horizon_steps
    stops = (stop_candidates(scene, steps, config.stop_decels_mps2, follow=config.follow_candidate)
             if config.stop_decels_mps2 else np.zeros((0, steps, 4)))
    return SceneVectors(
        vectors=vectors[:, : config.num_features].astype(np.float32),
        polyline=np.concatenate([agent_idx, map_idx, signal_idx]).astype(np.int64),
        polyline_ids=ids,
        polyline_types=types,
        targets=targets.astype(np.float32),
        ego_pose=pose,
        ego_speed_mps=float(scene.ego_now[3]),
        ego_accel_mps2=accel,
        ego_yaw_rate_radps=yaw_rate,
        stops=trajectory_to_ego_frame(stops, pose).astype(np.float32),
    )
