"""Open-loop candidate scores and the attention snapshot, with an untrained checkpoint on tiny."""

import numpy as np
import pytest
import torch

from eval.candidates import CandidateScores, attention_figure, find_snapshot, score_candidates
from planner.checkpoint import planner_payload, save_checkpoint
from planner.dataset import DataConfig, build_dataset
from planner.learned import LearnedPlanner
from planner.model import ConstraintPlanner, ModelConfig


def untrained(tmp_path, variant: str, seed: int = 0) -> LearnedPlanner:
    torch.manual_seed(seed)
    model = ConstraintPlanner(ModelConfig(), use_constraint=variant != "baseline")
    return LearnedPlanner(save_checkpoint(tmp_path / f"{variant}.pt", planner_payload(model, variant, DataConfig())))


def test_summary_of_hand_made_scores():
    # Two scenes: in the first the top-reward candidate violates and the chosen one does not.
    s = CandidateScores(scene=np.array([0, 0, 0, 1, 1]), reward_gap=np.array([0.0, -1.0, -2.0, 0.0, -0.5]),
                        constraint=np.array([0.1, 0.9, 0.8, 0.7, 0.2]),
                        violating=np.array([True, False, False, False, True]),
                        reward_top=np.array([True, False, False, True, False]),
                        chosen=np.array([False, True, False, True, False]))
    out = s.summary()
    assert out["scenes"] == 2 and out["candidates"] == 5 and out["violating_candidates_pct"] == 40.0
    assert out["reward_top_violates_pct"] == 50.0 and out["chosen_violates_pct"] == 0.0
    assert out["constraint_auroc"] == 1.0  # every violating candidate has a lower c than every safe one


@pytest.mark.sumo
def test_candidates_of_logged_scenes_are_scored_and_labelled(tmp_path, tiny_recording):
    planner = untrained(tmp_path, "collision+offroad+stuck")
    pairs = [(tiny_recording, sc) for sc in tiny_recording.scenarios[:3]]
    ds = build_dataset(pairs, planner.data_config, tmp_path / "samples")
    idx = list(range(min(len(ds), 20)))
    s = score_candidates(planner, ds, idx)
    assert s.scenes == len(idx)
    for k in range(s.scenes):
        mine = s.scene == k
        assert s.chosen[mine].sum() == 1 and s.reward_top[mine].sum() == 1
        assert s.reward_gap[mine].max() == 0.0 and s.reward_gap[mine & s.reward_top][0] == 0.0
    assert ((s.constraint > 0) & (s.constraint < 1)).all()
    summary = s.summary()
    assert 0.0 <= summary["chosen_violates_pct"] <= 100.0 and summary["candidates"] == len(s.scene)


@pytest.mark.sumo
def test_the_attention_snapshot_draws_both_planners(tmp_path, tiny_recording):
    baseline, constrained = untrained(tmp_path, "baseline"), untrained(tmp_path, "collision", seed=1)
    snap = find_snapshot([(tiny_recording, sc) for sc in tiny_recording.scenarios[:2]], baseline, constrained)
    assert snap is not None and len(snap.plans) == 2 and snap.expert_xy.shape == (30, 2)
    assert (snap.plans[0].constraints == 1.0).all()  # the baseline's c
    image = attention_figure([snap], ("baseline", "collision"))
    assert image.ndim == 3 and image.shape[2] == 3 and image.std() > 0
