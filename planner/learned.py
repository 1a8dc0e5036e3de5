"""The ``learned`` planner: a trained checkpoint of one variant planning on the scene it is given."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from planner.checkpoint import file_hash, load_checkpoint
from planner.dataset import DataConfig, collate_inputs
from planner.model import ConstraintPlanner, ModelConfig
from planner.plan import Plan
from planner.scene import Scene
from planner.tracking import default_lookahead_s, tracked_trajectory
from planner.variants import uses_constraint
from planner.vectorize import (
    map_features,
    route_flags,
    route_targets,
    states_to_map_frame,
    vectorize,
)
from sumo_scenarios.recording import Recording, Scenario


class LearnedPlanner:
    """Plans with a checkpoint: M candidates to the top targets, scored by reward and constraint.

    The Plan holds the candidates in the map frame, r, c (1 for the baseline variant), P = c e^r /
    sum(c e^r), the most probable candidate, and the ego's attention over the scene's polylines with
    their ids (agent ids, then ``centre:``/``boundary:``/``crossing:`` map segment ids).
    """

    name = "learned"

    def __init__(self, checkpoint: str | Path, device: str = "cpu", num_targets: int | None = None,
                 branch_targets: bool = False, constraint_power: float = 1.0, follow_candidate: bool | None = None,
                 track_lookahead_s: float | None = None):
        """``num_targets`` overrides the checkpoint's candidate count M (no weight depends on it);
        ``constraint_power`` k chooses by c^k e^r (the paper's c e^r: k = 1); ``follow_candidate``
        adds (True) or drops (False) the route-following candidate of planner.stops whatever the
        checkpoint was trained with (None: as trained); ``track_lookahead_s`` is the speed tracker's
        lookahead (planner.tracking: the ego is handed the chosen plan as the tracker drives it; 0
        hands it the chosen plan itself; None: ``tracking.default_lookahead_s`` of the checkpoint).
        Targets lie on the ego's route only: a planner is given its route, and with the targets on
        the lanes that branch off it too (``branch_targets=True``, as in training, where they are
        the target classifier's negatives, and as TNT samples them) it took wrong exits at
        junctions and drove on to the end of the map (docs/planner.md section 1).

        Torch is set to one thread: one scene gains nothing from more, and a plan then does not depend
        on how many cores the machine has or how many episodes run side by side."""
        if not constraint_power >= 0:
            raise ValueError(f"constraint_power must be at least 0, got {constraint_power}")
        self.constraint_power = float(constraint_power)
        torch.set_num_threads(1)
        ck = load_checkpoint(checkpoint)
        self.checkpoint = Path(checkpoint)
        self.checkpoint_hash = file_hash(checkpoint)
        self.variant = str(ck["variant"])
        self.data_config = DataConfig.from_dict(ck["data_config"])
        inference = {} if branch_targets else {"branch_length_m": 0.0}
        if follow_candidate is not None:
            inference["follow_candidate"] = bool(follow_candidate)
        self.data_config = replace(self.data_config, vectorize=replace(self.data_config.vectorize, **inference))
        self.device = torch.device(device)
        config = ModelConfig.from_dict(ck["model_config"])
        self.track_lookahead_s = default_lookahead_s(config.smoothing_tau_s, track_lookahead_s)
        if num_targets is not None:
            config = replace(config, num_targets=int(num_targets))
        self.model = ConstraintPlanner(config, use_constraint=uses_constraint(self.variant))
        self.model.load_state_dict(ck["model_state"])
        self.model.to(self.device).eval()

    def reset(self, scenario: Scenario, recording: Recording) -> None:
        """Prepare the static features of the episode's map and route, so that the first step is not slow."""
        v = self.data_config.vectorize
        roadmap = recording.roadmap
        map_features(roadmap, v.vector_spacing_m, v.max_segment_vectors)
        route_flags(roadmap, v.vector_spacing_m, v.max_segment_vectors, tuple(scenario.route_lanes))
        route_targets(roadmap, tuple(scenario.route_lanes), v.target_spacing_m, v.branch_length_m)

    def plan(self, scene: Scene) -> Plan:
        t0 = time.perf_counter()
        sv = vectorize(scene, self.data_config.vectorize)
        inp = collate_inputs([sv])
        if self.device.type != "cpu":
            inp = type(inp)(**{k: getattr(inp, k).to(self.device) for k in inp.__dataclass_fields__})
        with torch.inference_mode():
            out = self.model(inp)
            keep = out.candidate_mask[0]
            traj = out.trajectories[0, keep].double().cpu().numpy()
            rewards = out.rewards[0, keep].double().cpu().numpy()
            constraints = out.constraints[0, keep].double().cpu().numpy()
            attention = out.attention[0, : sv.num_polylines].double().cpu().numpy()
        plan = Plan.from_scores(states_to_map_frame(traj, sv.ego_pose), rewards, constraints, self.constraint_power,
                                attention=np.asarray(attention), attention_ids=sv.polyline_ids)
        executed = None
        if self.track_lookahead_s > 0:
            executed = tracked_trajectory(plan.trajectory, scene.ego_now, scene.dt_s, self.track_lookahead_s,
                                          self.model.config.limits)
        return replace(plan, executed=executed, planning_time_s=time.perf_counter() - t0)
