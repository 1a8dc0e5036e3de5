"""On-policy samples for the constraint head: the states that the planner itself drives into.

Logged driving shows c only the states a human visited. In closed loop the planner drifts into
others (into a junction turn a little fast, a little off its lane), and there c rated the plan that
r preferred as safe while it left the road (issue 10: seed 2's off-road episodes on validation, c
0.5-0.8 on the chosen off-road plan against 0.1-0.2 on the other off-road candidates). Collision and
off-road labels need no expert: they come from the map and the other agents' logged futures, so c
can be taught on any state. After chosen epochs the current model drives every training scenario
for ``drive_s`` from its start under log replay (the others follow their logs; the ego moves along
the first step of each plan as the learned planner hands it to the bridge, through its speed
tracker, with targets on its route, as the learned planner draws them), and every ``sample_every_s`` the scene becomes a sample that trains c alone
(DAgger, Ross et al. 2011, for the constraint head only: no expert drove those states, so the
imitation terms never see them). The samples of every collection are kept (DAgger's aggregation)
and drawn beside the logged ones.

The stuck label compares a candidate with the log's own motion from that time (the logged future
shifted to start at the ego); a scene is kept only when its candidates, as the collecting model
drew them, hold both a violator and a safe one (a scene of one class teaches the balanced loss
little).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import torch

from planner.dataset import (
    DataConfig,
    PlannerDataset,
    agent_future_boxes,
    collate_inputs,
    pack_samples,
    scenario_tracks,
)
from planner.labels import SAFE, VIOLATING, LabelKinds, constraint_labels
from planner.model import ConstraintPlanner
from planner.scene import DT_S, Scene, StateHistory, build_scene, history_from_tracks
from planner.tracking import default_lookahead_s, tracked_trajectory
from planner.vectorize import SceneVectors, states_to_map_frame, trajectory_to_ego_frame, vectorize
from sumo_scenarios.geometry import boxes_offroad, boxes_overlap
from sumo_scenarios.recording import Recording, Scenario
from sumo_scenarios.tracks import Tracks

ROLLOUT_BATCH = 64
"""Scenarios planned in one forward pass."""


@dataclass(frozen=True)
class OnPolicyConfig:
    """When on-policy samples are collected and how much they weigh in an epoch."""

    epochs: tuple[int, ...] = ()  # collect after these epochs (1-based); () = off
    share: float = 0.25  # on-policy batches per epoch, as a share of the logged batches
    sample_every_s: float = 0.5
    drive_s: float = 8.0  # each scenario is driven this long from its start (an inD scenario's length)
    stop_outside_m: float = 1.0  # a rollout ends once a corner of the ego box is this far off the map
    track_lookahead_s: float | None = None  # the ego moves as the learned planner hands it (None: default_lookahead_s)

    def __post_init__(self):
        if any(e < 1 for e in self.epochs) or not 0.0 <= self.share <= 4.0 or not self.sample_every_s > 0 \
                or not self.drive_s > 0 or not self.stop_outside_m > 0 \
                or not (self.track_lookahead_s is None or self.track_lookahead_s >= 0):
            raise ValueError(f"bad OnPolicyConfig: {self}")

    def collects_after(self, epoch: int) -> bool:
        """Whether a collection follows the 0-based ``epoch``."""
        return epoch + 1 in self.epochs


@dataclass
class _Rollout:
    """One scenario being driven: its tracks, the ego's driven history and where it is in the log."""

    rec: Recording
    sc: Scenario
    tracks: Tracks
    ego: int
    past: np.ndarray  # (H, 4) the ego's driven states, the last one now
    past_valid: np.ndarray  # (H,) the logged history's validity, True from the first driven state on
    first_step: int
    last_step: int  # the last step with the full logged horizon after it
    step: int = field(init=False)
    others: np.ndarray = field(init=False, repr=False)  # the indices of every track but the ego's

    def __post_init__(self):
        self.step = self.first_step
        self.others = np.array([i for i in range(len(self.tracks.ids)) if i != self.ego], dtype=int)

    def scene(self, history_steps: int) -> Scene:
        """The scene now: the others from the log, the ego from its driven history."""
        logged = history_from_tracks(self.tracks, self.step, history_steps)
        states, valid = logged.states.copy(), logged.valid.copy()
        states[self.ego], valid[self.ego] = self.past, self.past_valid
        history = StateHistory(logged.ids, logged.kinds, states, logged.sizes, valid)
        return build_scene(history, time_s=self.time_s, scenario=self.sc, roadmap=self.rec.roadmap)

    @property
    def time_s(self) -> float:
        return self.tracks.t0_s + self.step * DT_S

    def agent_boxes(self, horizon: int, radius_m: float) -> np.ndarray:
        """(A, T, 5) logged future boxes of the agents that come within ``radius_m`` of the ego (NaN where absent)."""
        return agent_future_boxes(self.tracks, self.others, slice(self.step + 1, self.step + 1 + horizon),
                                  self.past[-1, :2], radius_m)

    def crashed(self, stop_outside_m: float) -> bool:
        """Whether the ego box now touches a logged agent or lies ``stop_outside_m`` off the map:
        what would follow is a crashed car's drive, not a state a planner needs to learn from."""
        ego_box = np.concatenate([self.past[-1, :3], self.tracks.sizes[self.ego]])[None]
        if boxes_offroad(self.rec.roadmap.drivable_area, ego_box, stop_outside_m)[0]:
            return True
        present = self.others[self.tracks.valid[self.others, self.step]]
        boxes = np.concatenate([self.tracks.states[present, self.step, :3], self.tracks.sizes[present]], axis=1)
        return bool(len(present)) and bool(boxes_overlap(ego_box, boxes).any())


def collect(model: ConstraintPlanner, pairs: Sequence[tuple[Recording, Scenario]], data_config: DataConfig,
            kinds: LabelKinds, config: OnPolicyConfig, tag: str) -> tuple[PlannerDataset | None, dict[str, float]]:
    """Drive every scenario of ``pairs`` with ``model`` under log replay and return the on-policy
    samples (None when no scene qualified) and the collection's counts."""
    horizon = data_config.horizon_steps
    hist = data_config.vectorize.history_steps
    # Targets on the route only, as the learned planner drives (planner.learned: branch_targets).
    vcfg = replace(data_config.vectorize, branch_length_m=0.0)
    every = max(1, int(round(config.sample_every_s / DT_S)))
    active: list[_Rollout] = []
    for rec, sc in pairs:
        tracks, e, first, last = scenario_tracks(rec, sc, data_config)
        last = min(last, first + int(round(config.drive_s / DT_S)) - 1)
        if first <= last and tracks.valid[e, first: first + horizon + 1].all():
            window = slice(first - hist + 1, first + 1)
            active.append(_Rollout(rec, sc, tracks, e, tracks.states[e, window].copy(), tracks.valid[e, window].copy(),
                                   first, last))
    samples, net_index, net_paths = [], [], []
    counts = {"scenarios": float(len(active)), "plans": 0.0, "crashed": 0.0}
    model.eval()
    lookahead_s = default_lookahead_s(model.config.smoothing_tau_s, config.track_lookahead_s)
    while active:
        for lo in range(0, len(active), ROLLOUT_BATCH):
            chunk = active[lo: lo + ROLLOUT_BATCH]
            svs = [vectorize(r.scene(hist), vcfg) for r in chunk]
            with torch.inference_mode():
                out = model(collate_inputs(svs))
            counts["plans"] += len(chunk)
            for b, (r, sv) in enumerate(zip(chunk, svs, strict=True)):
                keep = out.candidate_mask[b]
                traj = states_to_map_frame(out.trajectories[b, keep].double().numpy(), sv.ego_pose)
                if (r.step - r.first_step) % every == 0:
                    sample = _sample(r, sv, traj, kinds, horizon, data_config.agent_future_radius_m)
                    if sample is not None:
                        net = str(r.rec.net_path)
                        if net not in net_paths:
                            net_paths.append(net)
                        net_index.append(net_paths.index(net))
                        samples.append(sample)
                chosen = int(out.probabilities[b, keep].argmax())
                moved = tracked_trajectory(traj[chosen], r.past[-1], DT_S, lookahead_s, model.config.limits, first=1)
                r.past = np.concatenate([r.past[1:], moved])
                r.past_valid = np.concatenate([r.past_valid[1:], [True]])
                r.step += 1
        still = []
        for r in active:
            if r.step > r.last_step or not r.tracks.valid[r.ego, r.step: r.step + horizon + 1].all():
                continue
            if r.crashed(config.stop_outside_m):
                counts["crashed"] += 1
                continue
            still.append(r)
        active = still
    counts["samples"] = float(len(samples))
    if not samples:
        return None, counts
    return PlannerDataset(pack_samples(samples, net_index, net_paths, f"onpolicy-{tag}")), counts


def _sample(r: _Rollout, sv: SceneVectors, candidates: np.ndarray, kinds: LabelKinds, horizon: int,
            radius_m: float) -> dict | None:
    """The on-policy sample of the scene now, or None when the candidates (map frame) are all of one
    class. Its ground truth is the log's motion from now, shifted to start at the ego."""
    future = r.tracks.states[r.ego, r.step + 1: r.step + 1 + horizon].copy()
    future[:, :2] += r.past[-1, :2] - r.tracks.states[r.ego, r.step, :2]
    agents = r.agent_boxes(horizon, radius_m)
    labels = constraint_labels(candidates, future, r.past[-1, :2], r.tracks.sizes[r.ego], agents,
                               r.rec.roadmap.drivable_area, kinds, "all").labels
    if not ((labels == VIOLATING).any() and (labels == SAFE).any()):
        return None
    return {"sv": sv, "gt": trajectory_to_ego_frame(future, sv.ego_pose), "ego_size": r.tracks.sizes[r.ego],
            "agents": agents, "time_s": r.time_s, "perturbed": True}
