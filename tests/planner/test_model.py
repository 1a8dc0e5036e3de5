from dataclasses import replace

import numpy as np
import pytest
import torch

from planner.dataset import collate_inputs
from planner.kinematics import SMOOTHING_TAU_S
from planner.labels import LabelKinds, constraint_labels
from planner.losses import LossWeights, total_loss
from planner.model import (
    ConstraintPlanner,
    ModelConfig,
    bernstein_basis,
    distinct_candidates,
    nms_select,
    selection_probabilities,
)
from planner.plan import selection_probabilities as selection_probabilities_np
from planner.vectorize import states_to_ego_frame, states_to_map_frame, vectorize
from tests.planner.scenes import EGO_SIZE, make_scene, straight_roadmap


@pytest.fixture(scope="module")
def scenes():
    rm = straight_roadmap()
    return [
        make_scene(rm, ego=(20.0, -1.6, 0.0, 10.0), agents=[("lead", "car", 45.0, -1.6, 0.0, 3.0)]),
        make_scene(rm, ego=(60.0, 1.6, 0.0, 5.0), route=("E0_1",),
                   agents=[("b", "bicycle", 70.0, 1.6, 0.0, 4.0), ("p", "pedestrian", 75.0, 4.0, -1.5, 1.0)]),
    ]


def expert_future(scene, speed=None):
    """The ego's constant-speed future (T, 4) in its own frame."""
    v = scene.ego_now[3] if speed is None else speed
    t = 0.1 * np.arange(1, 31)
    return np.stack([v * t, np.zeros(30), np.zeros(30), np.full(30, v)], axis=1)


def test_gradients_reach_every_parameter_with_node_completion(scenes):
    torch.manual_seed(0)
    model = ConstraintPlanner(ModelConfig(node_completion=True, node_mask_fraction=0.5))
    svs = [vectorize(s) for s in scenes]
    inp = collate_inputs(svs)
    gt = torch.tensor(np.stack([expert_future(s) for s in scenes]), dtype=torch.float32)
    node_mask = model.node_mask(inp, torch.Generator().manual_seed(1))
    assert node_mask.any() and not node_mask[inp.polyline_slot % inp.polyline_mask.shape[1] == 0].any()
    out = model(inp, gt_target=gt[:, -1, :2], node_mask=node_mask)
    # Labels from the real labelling code, on the map-frame candidates.
    labels = torch.full(out.candidate_mask.shape, -1)
    for b, (sv, sc) in enumerate(zip(svs, scenes, strict=True)):
        idx = torch.nonzero(out.candidate_mask[b]).flatten()
        cand = states_to_map_frame(out.trajectories[b, idx].detach().numpy(), sv.ego_pose)
        v = constraint_labels(cand, states_to_map_frame(gt[b].numpy(), sv.ego_pose), sv.ego_pose[:2], EGO_SIZE,
                              np.zeros((0, 30, 5)), sc.roadmap.drivable_area, LabelKinds(), "all")
        labels[b, idx] = torch.from_numpy(v.labels.astype(np.int64))
        labels[b, idx[(v.best + 1) % len(idx)]] = 0  # at least one violator per scene, whatever the random model drew
    loss, parts = total_loss(out, inp, gt, labels, LossWeights(), balanced_constraint=True)
    assert set(parts) == {"target_cls", "target_offset", "motion", "heading", "speed", "control_change", "first_yaw",
                          "target_reach", "end_heading", "yaw_change", "yaw_jerk", "reward", "constraint", "node_completion"}
    loss.backward()
    silent = [name for name, p in model.named_parameters() if p.grad is None or not (p.grad != 0).any()]
    assert silent == []


def test_outputs_are_consistent_and_padding_does_not_change_a_scene(scenes):
    torch.manual_seed(0)
    model = ConstraintPlanner(ModelConfig()).eval()
    svs = [vectorize(s) for s in scenes]
    with torch.no_grad():
        both = model(collate_inputs(svs))
        alone = model(collate_inputs(svs[1:]))
    m = int(both.selected_mask[1].sum())
    assert 0 < m <= 50 and both.trajectories.shape[2:] == (30, 4)
    assert torch.allclose(both.probabilities.sum(dim=1), torch.ones(2))
    torch.testing.assert_close(both.trajectories[1, :m], alone.trajectories[0, :m], atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(both.rewards[1, :m], alone.rewards[0, :m], atol=1e-5, rtol=1e-5)
    p1 = svs[1].num_polylines
    torch.testing.assert_close(both.attention[1, :p1], alone.attention[0, :p1], atol=1e-6, rtol=1e-5)
    assert torch.allclose(both.attention[1].sum(), torch.tensor(1.0)) and (both.attention[1, p1:] == 0).all()
    # Trajectories start from the ego's current state: the first step is about v dt ahead.
    first = both.trajectories[0, :, 0]
    assert (first[:, 0] - 1.0).abs().max() < 0.2 and first[:, 1].abs().max() < 0.1


def test_baseline_model_has_constraint_one():
    torch.manual_seed(0)
    scene = make_scene(straight_roadmap())
    model = ConstraintPlanner(ModelConfig(), use_constraint=False).eval()
    with torch.no_grad():
        out = model(collate_inputs([vectorize(scene)]))
    assert (out.constraints == 1.0).all()
    m = out.candidate_mask[0]
    p = torch.softmax(out.rewards[0, m], 0)
    torch.testing.assert_close(out.probabilities[0, m], p)


def test_nms_suppresses_targets_closer_than_the_threshold():
    pts = np.array([[0.0, 0.0], [0.5, 0.0], [3.0, 0.0], [3.2, 0.0], [10.0, 0.0]])
    scores = np.array([5.0, 4.0, 3.0, 2.0, 1.0])
    assert nms_select(pts, scores, 3, 1.0).tolist() == [0, 2, 4]
    # Fewer survivors than M: the best suppressed ones fill up.
    assert nms_select(pts, scores, 4, 1.0).tolist() == [0, 2, 4, 1]
    assert sorted(nms_select(pts[:2], scores[:2], 3, 1.0).tolist()) == [0, 1]


def test_torch_selection_probabilities_match_the_numpy_contract():
    r = torch.tensor([[2.0, -1.0, 0.5, 30.0]])
    c = torch.tensor([[0.9, 0.1, 0.0, 0.7]])
    mask = torch.tensor([[True, True, True, False]])
    p = selection_probabilities(r, c, mask)[0, :3].numpy()
    np.testing.assert_allclose(p, selection_probabilities_np(r[0, :3].numpy(), c[0, :3].numpy()), rtol=1e-6)
    zero = selection_probabilities(r, torch.zeros_like(c), mask)[0, :3].numpy()
    np.testing.assert_allclose(zero, selection_probabilities_np(r[0, :3].numpy(), np.zeros(3)), rtol=1e-6)


def test_ego_frame_future_round_trip(scenes):
    sv = vectorize(scenes[1])
    fut = expert_future(scenes[1])
    np.testing.assert_allclose(states_to_ego_frame(states_to_map_frame(fut, sv.ego_pose), sv.ego_pose), fut, atol=1e-9)


def test_candidates_that_repeat_an_earlier_one_are_masked():
    traj = torch.zeros(1, 4, 3, 4)
    traj[0, 1, :, 0] = 0.1  # within 0.2 m of candidate 0 at every step
    traj[0, 2, :, 0] = torch.tensor([0.0, 0.0, 1.0])  # apart at the last step
    traj[0, 3, :, 0] = 0.05  # close to 0 and 1, but 1 is masked: still a repeat of 0
    mask = torch.ones(1, 4, dtype=torch.bool)
    assert distinct_candidates(traj, mask, 0.2).tolist() == [[True, False, True, False]]
    assert distinct_candidates(traj, mask, 0.0).all()


def test_bernstein_controls_start_at_the_current_control_and_stay_in_the_hull():
    basis = bernstein_basis(5, 30)
    torch.testing.assert_close(basis.sum(0), torch.ones(30))  # a partition of unity
    coeffs = torch.tensor([0.3, -1.0, 2.0, 0.5, 0.0, 1.0])
    u = coeffs @ basis
    assert abs(u[0].item() - 0.3) < 0.35 and u.min() >= -1.0 and u.max() <= 2.0
    assert torch.abs(torch.diff(u)).max() < 0.3  # smooth: no step-to-step jumps


def test_plans_start_from_the_current_yaw_rate(scenes):
    torch.manual_seed(0)
    model = ConstraintPlanner(ModelConfig()).eval()
    inp = collate_inputs([vectorize(scenes[0])])
    turning = replace(inp, ego_controls=torch.tensor([[0.0, 0.3]]))
    with torch.no_grad():
        out = model(turning)
    heading = out.controls[0, :, 0, 1]
    # The first applied yaw rate is near the current 0.3 rad/s for every motion candidate.
    assert (heading - 0.3).abs().max() < 0.15


def test_free_basis_lets_a_plan_leave_the_current_yaw_rate_at_once(scenes):
    # basis_from_controls=False: every coefficient is the network's, so the first applied yaw rate
    # is the filter's first step from the current one towards the network's first coefficient.
    torch.manual_seed(0)
    model = ConstraintPlanner(ModelConfig(basis_from_controls=False, smoothing_tau_s=SMOOTHING_TAU_S)).eval()
    assert model.motion_head[-1].out_features == 2 * 6
    with torch.no_grad():
        model.motion_head[-1].weight.zero_()
        model.motion_head[-1].bias.copy_(torch.tensor([0.0] * 6 + [-3.0] * 6))  # yaw-rate coefficients near -1
        inp = replace(collate_inputs([vectorize(scenes[0])]), ego_controls=torch.tensor([[0.0, 0.3]]))
        first = model(inp).controls[0, :, 0, 1]
    alpha = 1.0 - np.exp(-model.config.dt_s / model.config.smoothing_tau_s)
    target = -model.config.limits.max_yaw_rate_radps * np.tanh(3.0)
    torch.testing.assert_close(first, torch.full_like(first, 0.3 + alpha * (target - 0.3)), atol=0.02, rtol=0)


def test_agent_gaps_are_box_clearances_to_agents_moving_on_at_their_velocity():
    from planner.dataset import collate_inputs
    from planner.model import GAP_CLIP_M, agent_gaps
    from planner.vectorize import vectorize
    from tests.planner.scenes import make_scene, straight_roadmap

    # A car standing 12 m ahead, one passing in the next lane at 10 m/s; the ego's two candidates
    # drive on at 5 m/s and stand.
    scene = make_scene(straight_roadmap(), ego=(40.0, -1.6, 0.0, 5.0),
                       agents=[("s", "car", 52.0, -1.6, 0.0, 0.0), ("f", "car", 40.0, 1.6, 0.0, 10.0)])
    t = torch.arange(1, 31) * 0.1
    traj = torch.zeros(1, 2, 30, 4)
    traj[0, 0, :, 0] = 5.0 * t
    gaps = agent_gaps(collate_inputs([vectorize(scene)]), traj, 0.1)[0]
    assert gaps[1, -1].item() == pytest.approx(12.0 - 4.5)  # standing: the car's rear 7.5 m ahead
    assert gaps[1, 0].item() == pytest.approx(3.2 - 1.8)  # beside the passing car: its lateral clearance
    assert gaps[0, 19].item() == pytest.approx(-1.8)  # 10 m on, inside the standing car
    alone = make_scene(straight_roadmap(), ego=(40.0, -1.6, 0.0, 5.0))
    assert (agent_gaps(collate_inputs([vectorize(alone)]), traj, 0.1) == GAP_CLIP_M[1]).all()


def test_scatter_max_gives_torchs_values_and_gradients_and_splits_ties():
    from planner.model import scatter_max

    g = torch.Generator().manual_seed(0)
    values = torch.rand(50, 8, generator=g) + 0.1  # positive: where the max is, torch's amax backward is the reference
    index = torch.sort(torch.randint(0, 12, (50,), generator=g)).values
    grad = torch.randn(12, 8, generator=g)
    ours, ref = values.clone().requires_grad_(True), values.clone().requires_grad_(True)
    out = scatter_max(ours, index, 12)
    expected = ref.new_zeros(12, 8).scatter_reduce(0, index[:, None].expand(-1, 8), ref, reduce="amax", include_self=False)
    assert torch.equal(out, expected)
    out.backward(grad)
    expected.backward(grad)
    assert torch.equal(ours.grad, ref.grad)
    tied = torch.tensor([[1.0], [3.0], [3.0], [2.0]], requires_grad=True)
    scatter_max(tied, torch.tensor([0, 0, 0, 1]), 2).backward(torch.tensor([[1.0], [5.0]]))
    assert tied.grad.flatten().tolist() == [0.0, 0.5, 0.5, 5.0]
