"""Training losses: TNT's three stages, the paper's constraint loss and VectorNet's node completion.

- target: cross-entropy over the candidates with the one nearest the ground-truth endpoint as the
  positive, plus a Huber loss on that candidate's offset (TNT's L_S1);
- motion: Huber on the positions, the wrapped heading and the speed of the trajectory rolled out
  towards the ground-truth target (teacher forcing, TNT's L_S2 with heading and speed added: on
  positions alone the heading and the controls are free, and issue 10 measured one zig-zag of yaw
  rates in every scene);
- control change: the mean squared change of acceleration and yaw rate from step to step, the first
  step against the ego's current controls, on the teacher trajectory and every candidate;
- yaw change (off by default): Huber on the step-to-step change of the yaw rate in units of
  ``YAW_CHANGE_UNIT_RADPS``, on the teacher trajectory and every candidate: the control change
  term's squares leave the small wiggles and the last half second's turn of the plans free;
- first yaw: Huber on the teacher trajectory's first-step yaw rate against the expert's. Closed
  loop drives only the first 0.1 s of each plan, and the whole-trajectory terms leave a constant
  first-step yaw rate of about 0.01 rad/s free, which 10 Hz replanning integrates into a drift to
  one side (issue 10, the weak seeds). The yaw rate alone: the human's first 0.1 s of a departure
  from standstill is nearly at rest in 69 % of the training samples, and a first try that imitated
  each scene's first acceleration too stalled more; the batch mean of the yaw-rate error
  alone left the straight scenes' bias in place (docs/results.md, eighth round);
- target reaching: Huber between each candidate's endpoint and its target (TNT trains the motion
  only towards the ground-truth target, so the other candidates did not go where they were sent);
- reward: cross-entropy of softmax(r) against softmax(-D / alpha), D the squared L2 distance of a
  candidate to the ground truth over the whole trajectory (TNT's scoring loss L_S3, maximum entropy);
- constraint (the paper's Eq. 5): 1 / (|violators| + 1) * (sum over violators of BCE(c, 0) +
  BCE(c_best, 1)), per scene, averaged over the scenes that have labels; under the ``all`` label
  scheme, class-balanced: half the mean BCE over the safe candidates plus half over the violators;
- node completion: Huber between the predicted and the actual features of the masked polylines.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import torch
import torch.nn.functional as F

from planner.labels import BEST, VIOLATING
from planner.model import ModelInput, ModelOutput
from planner.scene import DT_S

REWARD_ALPHA = 0.01
"""TNT's temperature of the scoring target softmax(-D / alpha): with D in m^2 it is all but one-hot
on the candidate nearest the ground truth, the same candidate that the constraint labels call best."""


HEADING_M_PER_RAD = 5.0
"""A heading error weighs like this many metres per radian (0.1 rad like 0.5 m)."""
YAW_RATE_CHANGE_SCALE_S = 10.0
"""A yaw-rate change of 0.1 rad/s per step weighs like an acceleration change of 1 m/s^2."""
END_HEADING_SCALE_PER_RAD = 50.0
"""The end heading term's unit is 0.02 rad (about 1 degree): an overshoot of 0.1 rad at the end of
the horizon, which the heading term averages over 30 steps, pulls with a full gradient here."""
YAW_CHANGE_UNIT_RADPS = 0.01
"""The yaw change term's unit: a change of 0.01 rad/s per step (the plans' mean of the twelfth round,
five times the expert's) sits at the Huber loss's bend (0.5); the control change term's squares give
it 0.01, and with its weight of 0.1 it costs 0.001, a 400th of one degree of end heading error (0.38)."""
FIRST_YAW_SCALE_S = 100.0
"""The first yaw term's unit is 0.01 rad/s, so a bias of that size (it leaves a lane within about
10 s) sits at the Huber loss's bend and pulls with a full gradient; in units of 0.1 rad/s it sat
deep in the quadratic part and pulled with a tenth of it."""


@dataclass(frozen=True)
class LossWeights:
    """Weights of the loss terms: TNT's lambda_1 = 0.1 (targets), lambda_2 = 1 (motion); the
    reward (TNT's lambda_3 = 0.1) weighs 1 here, because at 0.1 its argmax was the candidate
    nearest the log in only 5-36 % of training scenes (issue 10); the constraint stream is a
    second scoring stream and weighs the same; node completion 1 as in VectorNet. Heading, speed,
    control change and target reaching are issue 10's additions to the motion loss (0 switches
    each off). The first yaw term is round eight's: without it a seed's motion head kept a constant
    first-step yaw rate of -0.011 to +0.008 rad/s, and the runs that drifted right left the road in
    half of their inD episodes (docs/results.md, eighth round); 0 gives the runs before it. The
    end heading term is the twelfth round's: seed 0 of `baseline` and `collision+offroad+stuck`
    with it recovered from a 10 degree turn to 2.0 and 1.7 degrees (3.5 and 3.4 without) and
    validated in closed loop at 0.808 and 0.850 (0.758 and 0.792), at the cost of a turn in the
    plans' last half second; docs/results.md, twelfth round. The yaw change term stays off: on seed 0
    of `collision+offroad+stuck` it smoothed the plans (yaw-rate change 14 to 1-4 times the expert's)
    and slowed the recovery from a perturbation as much (docs/results.md, thirteenth round). The yaw
    jerk term (the same at order 2) is the fourteenth round's trial, off by default."""

    target: float = 0.1
    motion: float = 1.0
    heading: float = 1.0
    speed: float = 0.5
    control_change: float = 0.1
    first_yaw: float = 1.0
    target_reach: float = 0.2
    end_heading: float = 1.0
    yaw_change: float = 0.0
    yaw_jerk: float = 0.0
    reward: float = 1.0
    constraint: float = 1.0
    node_completion: float = 1.0
    reward_alpha: float = REWARD_ALPHA


def trained_weights(saved: dict) -> LossWeights:
    """The weights a run recorded in its train_config trained with: a term it does not name was
    added after it and weighed 0 there."""
    return LossWeights(**{f.name: float(saved.get(f.name, 0.0)) for f in fields(LossWeights)})


def positive_target(targets: torch.Tensor, target_mask: torch.Tensor, gt_end: torch.Tensor) -> torch.Tensor:
    """(B,) index of the candidate (B, K, 2) nearest the ground-truth endpoint (B, 2)."""
    d = ((targets - gt_end[:, None]) ** 2).sum(-1).masked_fill(~target_mask, float("inf"))
    return d.argmin(dim=1)


def target_loss(logits: torch.Tensor, offsets: torch.Tensor, targets: torch.Tensor, target_mask: torch.Tensor,
                gt_end: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(classification, offset) losses of target selection, each averaged over the batch."""
    pos = positive_target(targets, target_mask, gt_end)
    cls = F.cross_entropy(logits, pos)
    rows = torch.arange(len(pos), device=pos.device)
    offset = F.smooth_l1_loss(offsets[rows, pos], gt_end - targets[rows, pos])
    return cls, offset


def wrap(angle_rad: torch.Tensor) -> torch.Tensor:
    """Angles wrapped to [-pi, pi)."""
    return torch.remainder(angle_rad + math.pi, 2.0 * math.pi) - math.pi


def motion_loss(teacher: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """Huber on positions (B, T, 2) of the teacher-forced trajectory against the ground truth."""
    return F.smooth_l1_loss(teacher[..., :2], gt[..., :2])


def heading_loss(teacher: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """Huber on the wrapped heading error (B, T), in metres at ``HEADING_M_PER_RAD``."""
    err = wrap(teacher[..., 2] - gt[..., 2]) * HEADING_M_PER_RAD
    return F.smooth_l1_loss(err, torch.zeros_like(err))


def speed_loss(teacher: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """Huber on the speed error (B, T) in m/s."""
    return F.smooth_l1_loss(teacher[..., 3], gt[..., 3])


def control_steps(controls: torch.Tensor, current: torch.Tensor) -> torch.Tensor:
    """Step-to-step change (B, M, T, 2) of controls (B, M, T, 2) ([accel, yaw rate]), the first step
    against the current controls (B, 2)."""
    prev = torch.cat([current[:, None, None, :].expand(-1, controls.shape[1], 1, -1), controls[..., :-1, :]], dim=2)
    return controls - prev


def _candidate_mean(per_candidate: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    if mask is None:
        return per_candidate.mean()
    return (per_candidate * mask).sum() / mask.sum().clamp(min=1)


def control_change_loss(controls: torch.Tensor, current: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """Mean squared step-to-step change of controls (B, M, T, 2) ([accel, yaw rate]), the first step
    against the current controls (B, 2); yaw-rate changes scaled by ``YAW_RATE_CHANGE_SCALE_S``.
    ``mask`` (B, M) selects the candidates that count."""
    change = control_steps(controls, current) * controls.new_tensor([1.0, YAW_RATE_CHANGE_SCALE_S])
    return _candidate_mean((change ** 2).sum(-1).mean(-1), mask)


def yaw_change_loss(controls: torch.Tensor, current: torch.Tensor, mask: torch.Tensor | None = None,
                    order: int = 1) -> torch.Tensor:
    """Mean Huber of the step-to-step yaw-rate change of controls (B, M, T, 2) in units of
    ``YAW_CHANGE_UNIT_RADPS``, the first step against the current controls (B, 2), over the
    candidates of ``mask`` (B, M). ``order=2`` takes the change of that change instead (the car's
    yaw rate steady before now): a flick costs about what it costs at order 1, a smooth S-curve
    back onto the lane a fraction of it."""
    change = control_steps(controls, current)[..., 1]
    for _ in range(order - 1):
        change = torch.diff(change, dim=-1, prepend=torch.zeros_like(change[..., :1]))
    change = change / YAW_CHANGE_UNIT_RADPS
    return _candidate_mean(F.smooth_l1_loss(change, torch.zeros_like(change), reduction="none").mean(-1), mask)


def end_heading_loss(teacher: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """Huber on the wrapped heading error of the last step (B,) of the teacher trajectory, in units of
    1 / ``END_HEADING_SCALE_PER_RAD``: a way back onto the lane that arrives at an angle (an arc to
    the endpoint instead of the logged S-curve) is all but free for the position and heading terms."""
    err = wrap(teacher[:, -1, 2] - gt[:, -1, 2]) * END_HEADING_SCALE_PER_RAD
    return F.smooth_l1_loss(err, torch.zeros_like(err))


def first_yaw_loss(teacher: torch.Tensor, gt: torch.Tensor, logged: torch.Tensor | None = None,
                   dt_s: float = DT_S) -> torch.Tensor:
    """Huber on the first-step yaw-rate error (in units of 1 / ``FIRST_YAW_SCALE_S``) of the
    teacher trajectory (B, T, 4) against the ground truth, over the ``logged`` (B,) scenes (None:
    all); both start from the ego's state, so their first headings differ by the difference of
    their first yaw rates times ``dt_s``. The constructed samples (recovery perturbations, obstacle
    copies) are left out: their first step is the construction's, not a driver's, and their errors
    of ~0.15 rad/s would set the term's gradient."""
    err = wrap(teacher[:, 0, 2] - gt[:, 0, 2]) / dt_s * FIRST_YAW_SCALE_S
    per_scene = F.smooth_l1_loss(err, torch.zeros_like(err), reduction="none")
    if logged is None:
        return per_scene.mean()
    return (per_scene * logged).sum() / logged.sum().clamp(min=1)


def target_reach_loss(trajectories: torch.Tensor, targets: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Huber between the endpoints of trajectories (B, M, T, 4) and their targets (B, M, 2) over the
    candidates of ``mask`` (B, M)."""
    err = F.smooth_l1_loss(trajectories[:, :, -1, :2], targets, reduction="none").sum(-1)
    return (err * mask).sum() / mask.sum().clamp(min=1)


def trajectory_distance(trajectories: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """(B, M) squared L2 distance of positions over the whole trajectory, the paper's s(tau, tau_gt)."""
    return ((trajectories[..., :2] - gt[:, None, :, :2]) ** 2).sum(dim=(-1, -2))


def reward_loss(rewards: torch.Tensor, mask: torch.Tensor, distance: torch.Tensor, alpha: float) -> torch.Tensor:
    """Cross-entropy of softmax(r) against softmax(-D / alpha) over the unmasked candidates (B, M)."""
    logp = torch.log_softmax(rewards.masked_fill(~mask, float("-inf")), dim=-1)
    target = torch.softmax((-distance / alpha).masked_fill(~mask, float("-inf")), dim=-1)
    return -(target * logp.masked_fill(~mask, 0.0)).sum(dim=-1).mean()


def constraint_loss(constraint_logits: torch.Tensor, labels: torch.Tensor, balanced: bool = False) -> torch.Tensor:
    """The paper's constraint loss over candidates (B, M) labelled 0 (violator), 1 (best) or -1.

    Per scene: (sum of BCE(c, 0) over the violators + BCE(c_best, 1)) / (|violators| + 1); the mean
    over the scenes with at least one label (0 when no scene has one). ``balanced`` (the ``all``
    label scheme, many 1s): per scene half the mean BCE of the 1s plus half the mean of the 0s (the
    whole weight on one class when the scene has only that one).
    """
    labelled = labels >= 0
    bce = F.binary_cross_entropy_with_logits(constraint_logits, (labels == BEST).to(constraint_logits.dtype),
                                             reduction="none")
    if balanced:
        pos, neg = (labels == BEST), (labels == VIOLATING)
        n_pos, n_neg = pos.sum(dim=1), neg.sum(dim=1)
        mean_pos = (bce * pos).sum(dim=1) / n_pos.clamp(min=1)
        mean_neg = (bce * neg).sum(dim=1) / n_neg.clamp(min=1)
        both = (n_pos > 0) & (n_neg > 0)
        per_scene = torch.where(both, 0.5 * (mean_pos + mean_neg), mean_pos + mean_neg)
    else:
        per_scene = (bce * labelled).sum(dim=1) / ((labels == VIOLATING).sum(dim=1) + 1)
    has = labelled.any(dim=1)
    if not has.any():
        return constraint_logits.sum() * 0.0
    return per_scene[has].mean()


def completion_loss(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Huber between predicted and actual features of the masked polylines (0 when none is masked)."""
    if predicted.shape[0] == 0:
        return predicted.sum() * 0.0
    return F.smooth_l1_loss(predicted, target)


def total_loss(out: ModelOutput, inputs: ModelInput, gt: torch.Tensor, labels: torch.Tensor | None,
               weights: LossWeights, balanced_constraint: bool = False, imitation: bool = True,
               logged: torch.Tensor | None = None) -> tuple[torch.Tensor, dict[str, float]]:
    """The weighted sum of every term of one forward pass, and each term's value.

    ``out`` is a ModelOutput with its teacher trajectory, ``inputs`` the ModelInput, ``gt`` (B, T, 4)
    the ground truth in the ego frame and ``labels`` (B, N) the constraint labels of the candidates
    (None: the variant trains no constraint head); ``balanced_constraint`` for the ``all`` labels.
    ``imitation=False`` leaves out every term that imitates ``gt`` (on-policy samples: only the
    constraint and node completion, which need no expert); ``logged`` (B,) marks the log's own
    samples, not recovery perturbations or obstacle copies (None: all are).
    """
    if not imitation:
        return _add_unsupervised(out.rewards.new_zeros(()), {}, out, labels, weights, balanced_constraint)
    gt_end = gt[:, -1, :2]
    cls, offset = target_loss(out.target_logits, out.target_offsets, inputs.targets, inputs.target_mask, gt_end)
    motion = motion_loss(out.teacher_trajectory, gt)
    heading = heading_loss(out.teacher_trajectory, gt)
    speed = speed_loss(out.teacher_trajectory, gt)
    m = out.controls.shape[1]
    learned = out.candidate_mask[:, :m]
    change = 0.5 * (control_change_loss(out.teacher_controls[:, None], inputs.ego_controls)
                    + control_change_loss(out.controls, inputs.ego_controls, learned))
    yaw_change = 0.5 * (yaw_change_loss(out.teacher_controls[:, None], inputs.ego_controls)
                        + yaw_change_loss(out.controls, inputs.ego_controls, learned))
    yaw_jerk = 0.5 * (yaw_change_loss(out.teacher_controls[:, None], inputs.ego_controls, order=2)
                      + yaw_change_loss(out.controls, inputs.ego_controls, learned, order=2))
    first_yaw = first_yaw_loss(out.teacher_trajectory, gt, logged)
    end_heading = end_heading_loss(out.teacher_trajectory, gt)
    reach = target_reach_loss(out.trajectories[:, :m], out.target_points, out.selected_mask)
    distance = trajectory_distance(out.trajectories.detach(), gt)
    reward = reward_loss(out.rewards, out.candidate_mask, distance, weights.reward_alpha)
    parts = {"target_cls": cls, "target_offset": offset, "motion": motion, "heading": heading, "speed": speed,
             "control_change": change, "first_yaw": first_yaw, "target_reach": reach, "end_heading": end_heading,
             "yaw_change": yaw_change, "yaw_jerk": yaw_jerk, "reward": reward}
    total = (weights.target * (cls + offset) + weights.motion * motion + weights.heading * heading
             + weights.speed * speed + weights.control_change * change + weights.first_yaw * first_yaw
             + weights.target_reach * reach + weights.end_heading * end_heading + weights.yaw_change * yaw_change
             + weights.yaw_jerk * yaw_jerk + weights.reward * reward)
    return _add_unsupervised(total, parts, out, labels, weights, balanced_constraint)


def _add_unsupervised(total: torch.Tensor, parts: dict, out: ModelOutput, labels: torch.Tensor | None,
                      weights: LossWeights, balanced_constraint: bool) -> tuple[torch.Tensor, dict[str, float]]:
    """``total`` plus the terms that need no expert trajectory: constraint (when labelled) and node
    completion; every term's value."""
    if labels is not None:
        parts["constraint"] = constraint_loss(out.constraint_logits, labels, balanced_constraint)
        total = total + weights.constraint * parts["constraint"]
    if out.completion is not None:
        parts["node_completion"] = completion_loss(*out.completion)
        total = total + weights.node_completion * parts["node_completion"]
    return total, {k: float(v.detach()) for k, v in parts.items()}
