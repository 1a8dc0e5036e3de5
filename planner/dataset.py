"""Training samples cut from recordings, vectorised once and cached on disk, and batched per batch.

A sample is the scene of one scenario's ego at one time step (every ``sample_every_s`` from the
scenario's start while the log holds the ego's full future horizon), built with the same
``build_scene`` and ``vectorize`` as closed loop, plus what the losses and labels need: the ego's
logged future (ego frame), its size, the other agents' logged future boxes (map frame) and which
road map it is on.

The cache is one ``.npz`` of flat arrays (no pickles: loaded with ``allow_pickle=False``) named by a
hash of the recordings' files, the scenarios and the configuration.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import zlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from planner.checkpoint import file_hash
from planner.model import ModelInput
from planner.obstacles import (
    BESIDE_CLEARANCE_M,
    ObstacleConfig,
    beside,
    blocks_nothing,
    place_obstacle,
    stays_behind,
    with_obstacle,
)
from planner.recovery import (
    MIN_SPEED_MPS,
    RecoveryConfig,
    draw_perturbation,
    perturb_history,
    perturb_speed_history,
    recovery_future,
    speed_recovery_future,
)
from planner.scene import DT_S, Scene, StateHistory, build_scene, history_from_tracks
from planner.stops import stop_candidates
from planner.vectorize import SceneVectors, VectorizeConfig, trajectory_to_ego_frame, vectorize
from sumo_scenarios.errors import DataError
from sumo_scenarios.geometry import boxes_overlap
from sumo_scenarios.recording import Recording, Scenario
from sumo_scenarios.tracks import Tracks, tracks_from_log

SAMPLE_EVERY_S = 0.5
AGENT_FUTURE_RADIUS_M = 80.0
"""Agents whose logged future comes this close to the ego are kept for the collision labels: beyond
the reach of any candidate (30 m/s over 3 s minus the agent's own approach is well inside)."""
CACHE_FORMAT = 3
LEGACY_OBSTACLES = {"min_gap_m": 2.0, "close_range_m": 0.0, "beside_fraction": 0.0}
"""The obstacle placements of checkpoints written before the close range (creeping jams) and the
cars beside the path existed."""


@dataclass(frozen=True)
class DataConfig:
    """How samples are cut; with the VectorizeConfig part of the cache key."""

    sample_every_s: float = SAMPLE_EVERY_S
    agent_future_radius_m: float = AGENT_FUTURE_RADIUS_M
    vectorize: VectorizeConfig = field(default_factory=VectorizeConfig)
    recovery: RecoveryConfig = field(default_factory=RecoveryConfig)
    obstacles: ObstacleConfig = field(default_factory=ObstacleConfig)

    def __post_init__(self):
        if not self.sample_every_s > 0:
            raise ValueError(f"sample_every_s must be positive, got {self.sample_every_s}")

    @property
    def horizon_steps(self) -> int:
        return int(round(self.vectorize.horizon_s / DT_S))

    @staticmethod
    def from_dict(d: dict) -> DataConfig:
        d = dict(d)
        vectorize_fields = dict(d.get("vectorize", {}))
        # Checkpoints written before stop candidates, recovery and obstacle samples and signals had none.
        vectorize_fields.setdefault("stop_decels_mps2", ())
        vectorize_fields.setdefault("signal_features", False)
        d["vectorize"] = VectorizeConfig(**vectorize_fields)
        d["recovery"] = RecoveryConfig(**d.get("recovery", {"fraction": 0.0}))
        d["obstacles"] = ObstacleConfig(**{**LEGACY_OBSTACLES, **d.get("obstacles", {"fraction": 0.0})})
        return DataConfig(**d)


@dataclass(frozen=True, eq=False)
class Batch:
    """A training batch: the model input and, per scene, what losses and labels need."""

    inputs: ModelInput
    gt: torch.Tensor  # (B, T, 4) ego frame
    ego_pose: np.ndarray  # (B, 3) map frame
    ego_size: np.ndarray  # (B, 2)
    agent_boxes: list[np.ndarray]  # B x (A, T, 5) map frame, NaN where absent
    net_paths: list[str]  # B road maps (for the drivable area)
    logged: torch.Tensor  # (B,) bool: the log's own step (not a recovery perturbation or an obstacle copy)


def collate_inputs(scenes: Sequence[SceneVectors]) -> ModelInput:
    """Pad vectorised scenes into one batch: vectors stay flat, polylines and targets are padded to
    the largest scene of this batch."""
    counts = [sv.num_polylines for sv in scenes]
    p_max = max(counts)
    k_max = max(len(sv.targets) for sv in scenes)
    b = len(scenes)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    polyline = np.concatenate([sv.polyline + s for sv, s in zip(scenes, starts, strict=True)])
    slot = np.concatenate([i * p_max + np.arange(n) for i, n in enumerate(counts)])
    pmask = np.arange(p_max)[None, :] < np.asarray(counts)[:, None]
    targets = np.zeros((b, k_max, 2), dtype=np.float32)
    tmask = np.zeros((b, k_max), dtype=bool)
    for i, sv in enumerate(scenes):
        targets[i, : len(sv.targets)] = sv.targets
        tmask[i, : len(sv.targets)] = True
    stops = np.stack([sv.stops for sv in scenes]).astype(np.float32)
    return ModelInput(
        vectors=torch.from_numpy(np.concatenate([sv.vectors for sv in scenes])),
        polyline=torch.from_numpy(polyline.astype(np.int64)),
        polyline_slot=torch.from_numpy(slot.astype(np.int64)),
        polyline_mask=torch.from_numpy(pmask),
        targets=torch.from_numpy(targets),
        target_mask=torch.from_numpy(tmask),
        ego_speed=torch.tensor([sv.ego_speed_mps for sv in scenes], dtype=torch.float32),
        ego_controls=torch.tensor([[sv.ego_accel_mps2, sv.ego_yaw_rate_radps] for sv in scenes], dtype=torch.float32),
        stops=torch.from_numpy(stops),
    )


# ------------------------------------------------------------------------------- sample cutting

HASH_OMITTED_DEFAULTS = (("vectorize", "follow_candidate", False), ("recovery", "speed_catch_up_s", 0.0),
                         ("recovery", "speed_ramp_s", 0.0))
"""Configuration fields added after sample caches and training runs were made: at these values they
are left out of the hash, so that those caches stay valid and those runs resumable."""


def hashed_config(config: DataConfig) -> dict:
    """The configuration as the cache key hashes it (``asdict`` less ``HASH_OMITTED_DEFAULTS``)."""
    d = asdict(config)
    for section, name, default in HASH_OMITTED_DEFAULTS:
        if d[section][name] == default:
            del d[section][name]
    return d


def data_hash(pairs: Sequence[tuple[Recording, Scenario]], config: DataConfig) -> str:
    """A hash of the recordings' files, the scenarios and the configuration (the cache key)."""
    h = hashlib.sha256()
    h.update(json.dumps({"format": CACHE_FORMAT, "config": hashed_config(config)}, sort_keys=True).encode())
    digests: dict[str, str] = {}
    for rec, sc in pairs:
        key = str(rec.root)
        if key not in digests:
            files = [rec.root / "log.parquet", rec.net_path]
            digests[key] = "".join(file_hash(p) for p in files)
        h.update(digests[key].encode())
        h.update(json.dumps(asdict(sc), sort_keys=True).encode())
    return h.hexdigest()[:16]


@dataclass(frozen=True, eq=False)
class LoggedStep:
    """One step of a scenario's log where the ego has its full future horizon: the history of every
    agent up to it, and the tracks it was cut from (``ego`` and ``others`` index them)."""

    time_s: float
    step: int
    history: StateHistory
    tracks: Tracks
    ego: int
    others: np.ndarray
    horizon_steps: int

    @property
    def future(self) -> slice:
        """The steps of the horizon after this one, in ``tracks``."""
        return slice(self.step + 1, self.step + 1 + self.horizon_steps)


def scenario_tracks(rec: Recording, sc: Scenario, config: DataConfig) -> tuple[Tracks, int, int, int]:
    """The scenario's tracks (from one history before its start), the ego's index in them, and the
    first and last steps that can be planned from (a full history before, a full logged horizon after)."""
    if abs(rec.meta.frame_rate_hz * DT_S - 1.0) > 1e-6:
        raise DataError(rec.root / "recording.json", "meta.frame_rate_hz", f"{1 / DT_S:g} Hz (resampled logs)",
                        f"{rec.meta.frame_rate_hz}")
    hist = config.vectorize.history_steps
    t0 = sc.start_s - DT_S * (hist - 1)
    tracks = tracks_from_log(rec.log, t0, sc.end_s, DT_S, str(rec.root / "log.parquet"))
    if sc.ego_id not in tracks.ids:
        raise DataError(rec.root / "log.parquet", "agent_id", f"the ego {sc.ego_id!r} of scenario {sc.id}", "absent")
    return tracks, tracks.index(sc.ego_id), hist - 1, tracks.steps - config.horizon_steps - 1


def logged_steps(rec: Recording, sc: Scenario, config: DataConfig) -> Iterator[LoggedStep]:
    """Every ``sample_every_s`` from the scenario's start, the steps whose ego has its full logged
    future horizon (the training samples and the diagnostics cut the same scenes)."""
    horizon = config.horizon_steps
    hist = config.vectorize.history_steps
    tracks, e, first, last = scenario_tracks(rec, sc, config)
    others = np.array([i for i in range(len(tracks.ids)) if i != e], dtype=int)
    every = max(1, int(round(config.sample_every_s / DT_S)))
    for step in range(first, last + 1, every):
        if not tracks.valid[e, step] or not tracks.valid[e, step + 1: step + 1 + horizon].all():
            continue
        yield LoggedStep(tracks.t0_s + step * DT_S, step, history_from_tracks(tracks, step, hist), tracks, e,
                         others, horizon)


def _scenario_samples(rec: Recording, sc: Scenario, config: DataConfig) -> list[dict]:
    vcfg = config.vectorize
    rec_cfg = config.recovery
    obs_cfg = config.obstacles
    rng = np.random.default_rng([rec_cfg.seed, zlib.crc32(sc.id.encode())])
    obs_rng = np.random.default_rng([obs_cfg.seed, zlib.crc32(sc.id.encode())])
    out = []
    for ls in logged_steps(rec, sc, config):
        history, e = ls.history, ls.ego
        now = ls.tracks.states[e, ls.step]
        ego_future = ls.tracks.states[e, ls.future]
        boxes = future_boxes(ls, config.agent_future_radius_m)
        scene_of = functools.partial(build_scene, time_s=ls.time_s, scenario=sc, roadmap=rec.roadmap)
        variants = [(scene_of(history), ego_future, False, boxes)]
        # One draw per step whether or not it perturbs, so that a sample's perturbation does not
        # depend on the samples before it.
        draw, (offset, rotation, speed_change) = rng.uniform(), draw_perturbation(rec_cfg, rng)
        if draw < rec_cfg.fraction and now[3] >= MIN_SPEED_MPS:
            states = history.states.copy()
            ego_now, way_back = now, ego_future
            if speed_change:
                states[e] = perturb_speed_history(states[e], speed_change, DT_S, rec_cfg.speed_ramp_s)
                way_back = speed_recovery_future(ego_future, now, speed_change, rec_cfg.return_s, DT_S,
                                                 rec_cfg.speed_catch_up_s)
                ego_now = states[e, -1]
            states[e] = perturb_history(states[e], offset, rotation)
            bent = StateHistory(history.ids, history.kinds, states, history.sizes, history.valid)
            way_back = recovery_future(way_back, ego_now, offset, rotation, rec_cfg.return_s, DT_S)
            variants.append((scene_of(bent), way_back, True, boxes))
        draw, where = obs_rng.uniform(), obs_rng.uniform()
        # The beside draws only where beside copies exist, so that the others match older caches.
        side = tuple(obs_rng.uniform(size=3)) if obs_cfg.beside_fraction > 0 else None
        # Without the close range (the placements before issue 10's creeping jams) only moving egos.
        if draw < obs_cfg.fraction and (obs_cfg.close_range_m > 0 or now[3] >= MIN_SPEED_MPS):
            variants += _obstacle_variant(ls, boxes, scene_of, obs_cfg, where, side)
        for scene, fut_v, perturbed, agents in variants:
            out.append(_sample(vectorize(scene, vcfg), fut_v, ls, perturbed, agents))
    return out


def _obstacle_variant(ls: LoggedStep, boxes: np.ndarray, scene_of: Callable[[StateHistory], Scene],
                      config: ObstacleConfig, where: float, side: tuple[float, float, float] | None) -> list:
    """The obstacle copy of a logged step whose agents' future boxes are ``boxes`` (planner.obstacles),
    its car ``where`` in [0, 1] along the placements; with ``side`` (three uniform draws: whether
    it stands beside the path, the clearance, the side) perhaps beside the path with the log kept
    as the target; nothing where the car cannot stand."""
    e, ego_size = ls.ego, ls.tracks.sizes[ls.ego]
    now, future = ls.tracks.states[e, ls.step], ls.tracks.states[e, ls.future]
    box = place_obstacle(now, future, float(ego_size[0]), config, where)
    if box is None:
        return []
    passes = side is not None and side[0] < config.beside_fraction
    if passes:
        lo, hi = BESIDE_CLEARANCE_M
        box = beside(box, float(ego_size[1]), lo + side[1] * (hi - lo), 1.0 if side[2] < 0.5 else -1.0)
    if not blocks_nothing(box, ls.history, e, boxes):
        return []
    scene = scene_of(with_obstacle(ls.history, box))
    if passes:
        target = future
        logged = np.concatenate([future[:, :3], np.broadcast_to(ego_size, (len(future), 2))], axis=1)
        if boxes_overlap(logged, box[None]).any():
            return []
    else:
        target = stop_candidates(scene, ls.horizon_steps, (config.max_decel_mps2,))[0]
        if not stays_behind(target, box, ego_size, config.max_decel_mps2):
            return []
    standing = np.tile(box, (ls.horizon_steps, 1))[None]
    return [(scene, target, True, np.concatenate([boxes, standing]))]


def future_boxes(ls: LoggedStep, radius_m: float) -> np.ndarray:
    """(A, T, 5) the logged boxes over the horizon of the agents whose future comes within
    ``radius_m`` of the ego now (NaN where absent): what the collision labels test against."""
    return agent_future_boxes(ls.tracks, ls.others, ls.future, ls.tracks.states[ls.ego, ls.step, :2], radius_m)


def agent_future_boxes(tracks: Tracks, others: np.ndarray, future: slice, centre_xy: np.ndarray,
                       radius_m: float) -> np.ndarray:
    """(A, T, 5) the boxes of ``others`` over the steps ``future`` of ``tracks``, for the agents whose
    future comes within ``radius_m`` of ``centre_xy`` (NaN where absent)."""
    fut_states = tracks.states[others, future]
    fut_valid = tracks.valid[others, future]
    near = np.linalg.norm(fut_states[..., :2] - centre_xy, axis=-1) <= radius_m
    keep = (near & fut_valid).any(axis=1)
    boxes = np.concatenate([fut_states[keep, :, :3],
                            np.broadcast_to(tracks.sizes[others[keep], None, :], (int(keep.sum()), fut_states.shape[1], 2))],
                           axis=-1)
    boxes[~fut_valid[keep]] = np.nan
    return boxes


def _sample(sv: SceneVectors, ego_future: np.ndarray, ls: LoggedStep, perturbed: bool, agents: np.ndarray) -> dict:
    """One sample: the vectorised scene, the ego's future in its frame and the agents' future boxes
    (A, T, 5)."""
    return {
        "sv": sv,
        "gt": trajectory_to_ego_frame(ego_future, sv.ego_pose),
        "ego_size": ls.tracks.sizes[ls.ego],
        "agents": agents,
        "time_s": ls.time_s,
        "perturbed": perturbed,
    }


class PlannerDataset:
    """Vectorised samples held as flat arrays; ``batch(indices)`` pads one batch."""

    def __init__(self, arrays: dict[str, np.ndarray]):
        self.a = arrays
        self.net_paths = [str(p) for p in arrays["net_paths"].tolist()]

    def __len__(self) -> int:
        return len(self.a["ego_speed"])

    @property
    def hash(self) -> str:
        return str(self.a["hash"])

    def scene_vectors(self, i: int) -> SceneVectors:
        a = self.a
        v0, v1 = a["vector_offsets"][i], a["vector_offsets"][i + 1]
        k0, k1 = a["target_offsets"][i], a["target_offsets"][i + 1]
        n_poly = int(a["polyline_counts"][i])
        return SceneVectors(
            vectors=a["vectors"][v0:v1], polyline=a["polyline"][v0:v1].astype(np.int64),
            polyline_ids=tuple(str(j) for j in range(n_poly)), polyline_types=np.zeros(n_poly, np.int64),
            targets=a["targets"][k0:k1], ego_pose=a["ego_pose"][i], ego_speed_mps=float(a["ego_speed"][i]),
            ego_accel_mps2=float(a["ego_controls"][i, 0]), ego_yaw_rate_radps=float(a["ego_controls"][i, 1]),
            stops=a["stops"][i],
        )

    def agent_boxes(self, i: int) -> np.ndarray:
        return self.a["agents"][self.a["agent_offsets"][i]: self.a["agent_offsets"][i + 1]].astype(float)

    def batch(self, indices: Sequence[int]) -> Batch:
        idx = [int(i) for i in indices]
        return Batch(
            inputs=collate_inputs([self.scene_vectors(i) for i in idx]),
            gt=torch.from_numpy(self.a["gt"][idx]),
            ego_pose=self.a["ego_pose"][idx],
            ego_size=self.a["ego_size"][idx].astype(float),
            agent_boxes=[self.agent_boxes(i) for i in idx],
            net_paths=[self.net_paths[int(self.a["net_index"][i])] for i in idx],
            logged=torch.from_numpy(~self.a["perturbed"][idx]),
        )


def pack_samples(samples: list[dict], net_index: list[int], net_paths: list[str], digest: str) -> dict[str, np.ndarray]:
    """Samples (``_sample``'s dicts) as the flat arrays of a PlannerDataset."""
    def offsets(sizes):
        return np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)

    svs = [s["sv"] for s in samples]
    horizon_shape = samples[0]["gt"].shape if samples else (0, 4)
    return {
        "hash": np.asarray(digest),
        "net_paths": np.asarray(net_paths, dtype=str),
        "net_index": np.asarray(net_index, dtype=np.int64),
        "vectors": np.concatenate([sv.vectors for sv in svs]) if svs else np.zeros((0, 0), np.float32),
        "polyline": np.concatenate([sv.polyline for sv in svs]).astype(np.int32) if svs else np.zeros(0, np.int32),
        "vector_offsets": offsets([len(sv.vectors) for sv in svs]),
        "polyline_counts": np.asarray([sv.num_polylines for sv in svs], dtype=np.int64),
        "targets": np.concatenate([sv.targets for sv in svs]) if svs else np.zeros((0, 2), np.float32),
        "target_offsets": offsets([len(sv.targets) for sv in svs]),
        "ego_pose": np.asarray([sv.ego_pose for sv in svs], dtype=np.float64).reshape(-1, 3),
        "ego_speed": np.asarray([sv.ego_speed_mps for sv in svs], dtype=np.float32),
        "ego_controls": np.asarray([[sv.ego_accel_mps2, sv.ego_yaw_rate_radps] for sv in svs],
                                   dtype=np.float32).reshape(-1, 2),
        "stops": (np.stack([sv.stops for sv in svs]).astype(np.float32) if svs
                  else np.zeros((0, 0, horizon_shape[0], 4), np.float32)),
        "perturbed": np.asarray([s["perturbed"] for s in samples], dtype=bool),
        "gt": np.asarray([s["gt"] for s in samples], dtype=np.float32).reshape(-1, *horizon_shape),
        "ego_size": np.asarray([s["ego_size"] for s in samples], dtype=np.float32).reshape(-1, 2),
        "agents": (np.concatenate([s["agents"] for s in samples]).astype(np.float32) if samples
                   else np.zeros((0, horizon_shape[0], 5), np.float32)),
        "agent_offsets": offsets([len(s["agents"]) for s in samples]),
        "time_s": np.asarray([s["time_s"] for s in samples], dtype=np.float64),
    }


def build_dataset(pairs: Sequence[tuple[Recording, Scenario]], config: DataConfig = DataConfig(),
                  cache_dir: str | Path | None = None) -> PlannerDataset:
    """The samples of every (recording, scenario) pair, from the cache when it holds them."""
    digest = data_hash(pairs, config)
    path = Path(cache_dir) / f"samples-{digest}.npz" if cache_dir is not None else None
    if path is not None and path.is_file():
        with np.load(path, allow_pickle=False) as f:
            return PlannerDataset({k: f[k] for k in f.files})
    samples, net_index, net_paths = [], [], []
    for rec, sc in pairs:
        net = str(rec.net_path)
        if net not in net_paths:
            net_paths.append(net)
        got = _scenario_samples(rec, sc, config)
        samples += got
        net_index += [net_paths.index(net)] * len(got)
    if not samples:
        raise DataError(None, "scenarios", "at least one sample with a full logged future horizon",
                        f"none in {len(pairs)} scenario(s)")
    arrays = pack_samples(samples, net_index, net_paths, digest)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.name}.{os.getpid()}.partial.npz")  # runs side by side may race
        np.savez(tmp, **arrays)
        tmp.replace(path)
    return PlannerDataset(arrays)
