import math

import pytest
import torch

from planner.losses import (
    constraint_loss,
    control_change_loss,
    end_heading_loss,
    first_yaw_loss,
    heading_loss,
    reward_loss,
    target_loss,
    target_reach_loss,
    trajectory_distance,
    yaw_change_loss,
)


def logit(p):
    return math.log(p / (1.0 - p))


def test_constraint_loss_equals_the_papers_formula_on_three_candidates():
    # Candidate 0 is the best (label 1), 1 violates (label 0), 2 is unlabelled.
    c = [0.9, 0.2, 0.6]
    logits = torch.tensor([[logit(p) for p in c]])
    labels = torch.tensor([[1, 0, -1]])
    by_hand = (-math.log(1.0 - 0.2) - math.log(0.9)) / (1 + 1)
    assert constraint_loss(logits, labels).item() == pytest.approx(by_hand, rel=1e-6)


def test_constraint_loss_two_violators_and_a_violating_best_averaged_over_scenes():
    c = torch.tensor([[0.7, 0.3, 0.4], [0.5, 0.8, 0.1]])
    labels = torch.tensor([[1, 0, 0], [0, -1, -1]])  # scene 2: the best violates, so no label 1
    scene1 = (-math.log(0.7) - math.log(0.7) - math.log(0.6)) / 3
    scene2 = -math.log(0.5) / 2
    got = constraint_loss(torch.logit(c), labels).item()
    assert got == pytest.approx((scene1 + scene2) / 2, rel=1e-6)
    # A scene without labels (the baseline) does not count.
    none = torch.full((1, 3), -1)
    assert constraint_loss(torch.zeros(1, 3), none).item() == 0.0


def test_reward_loss_is_cross_entropy_against_softmax_of_distance():
    r = torch.tensor([[1.0, 0.0, -1.0, 5.0]])
    mask = torch.tensor([[True, True, True, False]])
    d = torch.tensor([[2.0, 1.0, 3.0, 0.0]])
    alpha = 1.0
    p_target = torch.softmax(-d[0, :3] / alpha, 0)
    by_hand = -(p_target * torch.log_softmax(r[0, :3], 0)).sum()
    assert reward_loss(r, mask, d, alpha).item() == pytest.approx(by_hand.item(), rel=1e-6)
    # With TNT's alpha the target is one-hot on the nearest candidate.
    assert reward_loss(r, mask, d, 0.01).item() == pytest.approx(-torch.log_softmax(r[0, :3], 0)[1].item(), rel=1e-5)


def test_target_loss_positive_is_nearest_candidate_and_offset_regresses_the_rest():
    targets = torch.tensor([[[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]]])
    mask = torch.ones(1, 3, dtype=torch.bool)
    gt_end = torch.tensor([[10.5, 0.2]])
    logits = torch.tensor([[0.0, 2.0, 1.0]])
    offsets = torch.zeros(1, 3, 2)
    cls, off = target_loss(logits, offsets, targets, mask, gt_end)
    assert cls.item() == pytest.approx(-torch.log_softmax(logits[0], 0)[1].item(), rel=1e-6)
    huber = ((0.5 * 0.5 ** 2) + (0.5 * 0.2 ** 2)) / 2
    assert off.item() == pytest.approx(huber, rel=1e-6)


def test_trajectory_distance_is_squared_l2_over_the_whole_trajectory():
    gt = torch.zeros(1, 3, 4)
    traj = torch.zeros(1, 2, 3, 4)
    traj[0, 1, :, 1] = 2.0
    assert trajectory_distance(traj, gt).tolist() == [[0.0, 12.0]]


def test_balanced_constraint_loss_weighs_both_classes_half():
    c = torch.tensor([[0.9, 0.8, 0.6, 0.3]])
    labels = torch.tensor([[1, 1, 1, 0]])
    pos = -(math.log(0.9) + math.log(0.8) + math.log(0.6)) / 3
    neg = -math.log(0.7)
    assert constraint_loss(torch.logit(c), labels, balanced=True).item() == pytest.approx(0.5 * (pos + neg), rel=1e-6)
    only_safe = torch.tensor([[1, 1, -1, -1]])
    by_hand = -(math.log(0.9) + math.log(0.8)) / 2
    assert constraint_loss(torch.logit(c), only_safe, balanced=True).item() == pytest.approx(by_hand, rel=1e-6)


def test_heading_loss_wraps_and_control_change_starts_from_the_current_controls():
    gt = torch.zeros(1, 2, 4)
    teacher = torch.zeros(1, 2, 4)
    teacher[..., 2] = 2 * math.pi  # a full turn is no heading error
    assert heading_loss(teacher, gt).item() == pytest.approx(0.0, abs=1e-6)
    controls = torch.tensor([[[[1.0, 0.0], [1.0, 0.1]]]])  # (B=1, M=1, T=2, 2)
    current = torch.tensor([[0.0, 0.0]])
    # Changes: accel 1 then 0; yaw rate 0 then 0.1 (x10 = 1): mean over the two steps of 1 and 1.
    assert control_change_loss(controls, current).item() == pytest.approx(1.0, rel=1e-6)


def test_yaw_change_is_a_huber_on_yaw_rate_steps_in_hundredths_of_a_rad_per_s():
    current = torch.tensor([[0.5, 0.0]])
    steady = torch.zeros(1, 1, 4, 2)
    steady[..., 0] = torch.tensor([1.0, 2.0, 0.0, -1.0])  # acceleration changes do not count
    assert yaw_change_loss(steady, current).item() == 0.0
    flick = torch.zeros(1, 2, 4, 2)
    flick[0, 0, :, 1] = torch.tensor([0.0, 0.0, 0.0, 0.005])  # half a unit: 0.5 * 0.5^2 at one step of 4
    flick[0, 1, :, 1] = torch.tensor([0.0, 0.0, 0.0, 0.03])  # three units: linear, 3 - 0.5
    assert yaw_change_loss(flick[:, :1], current).item() == pytest.approx(0.125 / 4, rel=1e-4)
    assert yaw_change_loss(flick, current, torch.tensor([[False, True]])).item() == pytest.approx(2.5 / 4, rel=1e-4)
    # The first step is measured from the ego's current yaw rate.
    turning = torch.full((1, 1, 4, 2), 0.1)
    assert yaw_change_loss(turning, torch.tensor([[0.1, 0.1]])).item() == pytest.approx(0.0, abs=1e-9)


def test_yaw_jerk_prices_a_flick_and_leaves_a_steady_ramp_nearly_free():
    current = torch.tensor([[0.0, 0.0]])
    ramp = torch.zeros(1, 1, 6, 2)
    ramp[..., 1] = 0.01 * torch.arange(1, 7)  # a unit of change at every step: only the start changes it
    assert yaw_change_loss(ramp, current).item() == pytest.approx(0.5, rel=1e-4)
    assert yaw_change_loss(ramp, current, order=2).item() == pytest.approx(0.5 / 6, rel=1e-4)
    flick = torch.zeros(1, 1, 6, 2)
    flick[0, 0, 3, 1] = 0.03  # three units up and down again: changes +3, -3; second differences +3, -6, +3
    assert yaw_change_loss(flick, current).item() == pytest.approx(2 * 2.5 / 6, rel=1e-4)
    assert yaw_change_loss(flick, current, order=2).item() == pytest.approx((2.5 + 5.5 + 2.5) / 6, rel=1e-4)


def test_target_reach_is_the_endpoint_huber_over_the_valid_candidates():
    traj = torch.zeros(1, 2, 3, 4)
    traj[0, 0, -1, :2] = torch.tensor([10.0, 0.0])
    traj[0, 1, -1, :2] = torch.tensor([0.0, 0.0])
    targets = torch.tensor([[[10.5, 0.0], [50.0, 50.0]]])
    mask = torch.tensor([[True, False]])
    assert target_reach_loss(traj, targets, mask).item() == pytest.approx(0.5 * 0.5 ** 2, rel=1e-6)


def test_first_yaw_loss_weighs_only_the_first_steps_yaw_rate():
    gt = torch.zeros(1, 3, 4)
    gt[..., 3] = 10.0
    teacher = gt.clone()
    teacher[0, 1:, 2] = 0.5  # later steps, and speeds, are the other terms' business
    teacher[0, 0, 3] = 11.0
    teacher[0, 0, 2] = 2 * math.pi  # a full turn is no yaw rate
    assert first_yaw_loss(teacher, gt, dt_s=0.1).item() == pytest.approx(0.0, abs=1e-5)
    teacher[0, 0, 2] = 0.0005  # 0.005 rad/s (x100 = 0.5) in the first 0.1 s: Huber 0.5 * 0.5^2
    assert first_yaw_loss(teacher, gt, dt_s=0.1).item() == pytest.approx(0.5 * 0.5 ** 2, rel=1e-3)


def test_first_yaw_loss_leaves_out_constructed_samples():
    gt = torch.zeros(2, 3, 4)
    teacher = gt.clone()
    teacher[0, 0, 2] = 0.0005  # the log's own step: 0.005 rad/s off
    teacher[1, 0, 2] = 0.02  # a recovery sample: 0.2 rad/s off, not counted
    assert first_yaw_loss(teacher, gt, torch.tensor([True, False]), dt_s=0.1).item() == pytest.approx(0.5 * 0.5 ** 2, rel=1e-3)
    assert first_yaw_loss(teacher, gt, torch.tensor([False, False]), dt_s=0.1).item() == 0.0


def test_end_heading_loss_weighs_only_the_last_steps_heading():
    gt = torch.zeros(1, 3, 4)
    teacher = gt.clone()
    teacher[0, :-1, 2] = 0.3  # the way there is the other terms' business
    teacher[0, -1, 2] = 2 * math.pi  # a full turn is no heading error
    assert end_heading_loss(teacher, gt).item() == pytest.approx(0.0, abs=1e-5)
    teacher[0, -1, 2] = 0.01  # 0.01 rad (x50 = 0.5): Huber 0.5 * 0.5^2
    assert end_heading_loss(teacher, gt).item() == pytest.approx(0.5 * 0.5 ** 2, rel=1e-3)
