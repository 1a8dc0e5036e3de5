import numpy as np
import pytest
import torch

from planner.checkpoint import planner_payload, save_checkpoint
from planner.dataset import DataConfig
from planner.learned import LearnedPlanner
from planner.model import ConstraintPlanner, ModelConfig
from planner.plan import Plan
from planner.scene import build_scene, history_from_log
from planner.stops import STOP_DECELS_MPS2
from planner.tracking import tracked_trajectory
from tests.planner.scenes import make_scene, straight_roadmap

STOPS = len(STOP_DECELS_MPS2) + 1  # planner.stops: behind the first agent, then one per deceleration


def checkpoint(tmp_path, variant: str):
    torch.manual_seed(0)
    model = ConstraintPlanner(ModelConfig(), use_constraint=variant != "baseline")
    return save_checkpoint(tmp_path / f"{variant}.pt", planner_payload(model, variant, DataConfig()))


def test_learned_planner_returns_a_valid_plan(tmp_path):
    planner = LearnedPlanner(checkpoint(tmp_path, "collision+offroad+stuck"))
    assert planner.name == "learned"
    scene = make_scene(straight_roadmap(), ego=(20.0, -1.6, 0.3, 8.0),
                       agents=[("lead", "car", 40.0, -1.6, 0.0, 3.0), ("ped", "pedestrian", 30.0, 4.0, -1.5, 1.0)])
    plan = planner.plan(scene)
    assert isinstance(plan, Plan)
    n = len(plan.candidates)
    assert 0 < n <= 50 + STOPS and plan.candidates.shape == (n, 30, 4)
    assert plan.probabilities.sum() == pytest.approx(1.0)
    assert ((plan.constraints >= 0) & (plan.constraints <= 1)).all()
    assert plan.chosen == int(np.argmax(plan.probabilities))
    # Map frame: every candidate starts about one step ahead of the ego, along its heading.
    step = plan.candidates[:, 0, :2] - scene.ego_now[:2]
    assert np.abs(np.linalg.norm(step, axis=1) - 0.8).max() < 0.2
    assert np.abs(np.arctan2(step[:, 1], step[:, 0]) - 0.3).max() < 0.2
    assert plan.attention_ids[:3] == ("ego", "lead", "ped")
    assert len(plan.attention) == len(plan.attention_ids) and plan.attention.sum() == pytest.approx(1.0, abs=1e-5)
    assert plan.planning_time_s > 0


def test_baseline_checkpoint_plans_with_constraint_one(tmp_path):
    planner = LearnedPlanner(checkpoint(tmp_path, "baseline"))
    plan = planner.plan(make_scene(straight_roadmap()))
    assert (plan.constraints == 1.0).all()
    r = plan.rewards
    np.testing.assert_allclose(plan.probabilities, np.exp(r - r.max()) / np.exp(r - r.max()).sum(), rtol=1e-6)


@pytest.mark.sumo
def test_learned_planner_on_the_tiny_recording(tmp_path, tiny_recording):
    planner = LearnedPlanner(checkpoint(tmp_path, "collision"))
    sc = tiny_recording.scenarios[0]
    planner.reset(sc, tiny_recording)
    t = sc.start_s + 1.0
    scene = build_scene(history_from_log(tiny_recording.log, t, 11), time_s=t, scenario=sc,
                        roadmap=tiny_recording.roadmap)
    plan = planner.plan(scene)
    assert 0 < len(plan.candidates) <= 50 + STOPS and plan.probabilities.sum() == pytest.approx(1.0)
    assert any(i.startswith("centre:") for i in plan.attention_ids)


def test_the_candidate_count_can_be_lowered_at_inference(tmp_path):
    path = checkpoint(tmp_path, "collision")
    scene = make_scene(straight_roadmap(), ego=(20.0, -1.6, 0.0, 8.0))
    full, few = LearnedPlanner(path).plan(scene), LearnedPlanner(path, num_targets=5).plan(scene)
    assert len(few.candidates) <= 5 + STOPS < len(full.candidates)
    # The same network: the first candidates are the full planner's first (targets ranked by score),
    # and the stop candidates close both lists.
    np.testing.assert_allclose(few.candidates[:2], full.candidates[:2], atol=1e-5)
    np.testing.assert_allclose(few.candidates[-2:], full.candidates[-2:], atol=1e-5)


def test_a_constraint_power_chooses_by_c_to_that_power_times_e_to_the_r():
    from planner.plan import selection_probabilities

    r, c = np.array([2.0, 0.0]), np.array([0.5, 1.0])
    assert Plan.from_scores(np.zeros((2, 3, 4)), r, c).chosen == 0  # the paper: 0.5 e^2 > e^0
    strict = Plan.from_scores(np.zeros((2, 3, 4)), r, c, constraint_power=4.0)  # 0.5^4 e^2 = 0.46 < 1
    assert strict.chosen == 1
    np.testing.assert_allclose(strict.probabilities, selection_probabilities(r, c ** 4.0))
    np.testing.assert_allclose(Plan.from_scores(np.zeros((2, 3, 4)), r, c, constraint_power=0.0).probabilities,
                               np.exp(r) / np.exp(r).sum())


def test_the_learned_planner_takes_a_constraint_power(tmp_path):
    path = checkpoint(tmp_path, "collision+offroad+stuck")
    scene = make_scene(straight_roadmap(), ego=(20.0, -1.6, 0.0, 8.0), agents=[("lead", "car", 35.0, -1.6, 0.0, 0.0)])
    paper, strict = LearnedPlanner(path).plan(scene), LearnedPlanner(path, constraint_power=3.0).plan(scene)
    np.testing.assert_array_equal(paper.constraints, strict.constraints)
    weights = strict.constraints ** 3.0 * np.exp(strict.rewards - strict.rewards.max())
    np.testing.assert_allclose(strict.probabilities, weights / weights.sum(), rtol=1e-9)
    with pytest.raises(ValueError, match="constraint_power"):
        LearnedPlanner(path, constraint_power=-1.0)


def test_the_follow_candidate_can_be_added_at_inference(tmp_path):
    path = checkpoint(tmp_path, "collision+offroad+stuck")
    scene = make_scene(straight_roadmap(), ego=(20.0, -1.6, 0.0, 8.0))
    plain, more = LearnedPlanner(path).plan(scene), LearnedPlanner(path, follow_candidate=True).plan(scene)
    assert len(more.candidates) == len(plain.candidates) + 1
    # Every candidate of the plain menu is still there; the new one drives on along the lane.
    gap = np.abs(more.candidates[:, None] - plain.candidates[None]).max(axis=(2, 3))  # (N + 1, N)
    assert (gap.min(axis=0) < 1e-4).all()
    new = more.candidates[int(np.argmax(gap.min(axis=1)))]
    assert new[-1, 0] - 20.0 > 20.0 and np.abs(new[:, 1] + 1.6).max() < 0.05


def test_the_ego_is_handed_the_chosen_plan_as_the_speed_tracker_drives_it(tmp_path):
    path = checkpoint(tmp_path, "collision+offroad+stuck")
    scene = make_scene(straight_roadmap(), ego=(20.0, -1.6, 0.0, 0.0))
    tracked, plain = LearnedPlanner(path).plan(scene), LearnedPlanner(path, track_lookahead_s=0.0).plan(scene)
    np.testing.assert_array_equal(tracked.candidates, plain.candidates)
    assert tracked.chosen == plain.chosen and plain.executed is None
    np.testing.assert_array_equal(plain.trajectory, plain.candidates[plain.chosen])
    np.testing.assert_allclose(tracked.trajectory, tracked_trajectory(plain.trajectory, scene.ego_now, scene.dt_s))
    with pytest.raises(ValueError, match="track_lookahead_s"):
        LearnedPlanner(path, track_lookahead_s=-1.0)


def test_a_checkpoint_with_the_control_low_pass_is_handed_over_untracked_unless_asked(tmp_path):
    torch.manual_seed(0)
    model = ConstraintPlanner(ModelConfig(smoothing_tau_s=0.1), use_constraint=True)
    path = save_checkpoint(tmp_path / "lowpass.pt", planner_payload(model, "collision", DataConfig()))
    scene = make_scene(straight_roadmap(), ego=(20.0, -1.6, 0.0, 0.0))
    assert LearnedPlanner(path).plan(scene).executed is None
    assert LearnedPlanner(path, track_lookahead_s=1.5).plan(scene).executed is not None
