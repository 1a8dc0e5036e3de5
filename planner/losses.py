"""Training losses: TNT's three stages, the paper's constraint loss and VectorNet's node completion.

- target: cross-entropy over the candidates with the one nearest the ground-truth endpoint as the
  positive, plus a Huber loss on that candidate's offset (TNT's L_S1);
- motion: Huber on the positions of the trajectory rolled out towards the ground-truth target
  (teacher forcing, TNT's L_S2);
- reward: cross-entropy of softmax(r) against softmax(-D / alpha), D the squared L2 distance of a
  candidate to the ground truth over the whole trajectory (TNT's scoring loss L_S3, maximum entropy);
- constraint (the paper's Eq. 5): 1 / (|violators| + 1) * (sum over violators of BCE(c, 0) +
  BCE(c_best, 1)), per scene, averaged over the scenes that have labels;
- node completion: Huber between the predicted and the actual features of the masked polylines.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from planner.labels import BEST, VIOLATING

REWARD_ALPHA = 0.01
"""TNT's temperature of the scoring target softmax(-D / alpha): with D in m^2 it is all but one-hot
on the candidate nearest the ground truth, the same candidate that the constraint labels call best."""


@dataclass(frozen=True)
class LossWeights:
    """Weights of the loss terms: TNT's lambda_1 = 0.1 (targets), lambda_2 = 1 (motion) and
    lambda_3 = 0.1 (scoring); the constraint stream is a second scoring stream and weighs the same;
    node completion 1 as in VectorNet."""

    target: float = 0.1
    motion: float = 1.0
    reward: float = 0.1
    constraint: float = 0.1
    node_completion: float = 1.0
    reward_alpha: float = REWARD_ALPHA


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


def motion_loss(teacher: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """Huber on positions (B, T, 2) of the teacher-forced trajectory against the ground truth."""
    return F.smooth_l1_loss(teacher[..., :2], gt[..., :2])


def trajectory_distance(trajectories: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """(B, M) squared L2 distance of positions over the whole trajectory, the paper's s(tau, tau_gt)."""
    return ((trajectories[..., :2] - gt[:, None, :, :2]) ** 2).sum(dim=(-1, -2))


def reward_loss(rewards: torch.Tensor, mask: torch.Tensor, distance: torch.Tensor, alpha: float) -> torch.Tensor:
    """Cross-entropy of softmax(r) against softmax(-D / alpha) over the unmasked candidates (B, M)."""
    logp = torch.log_softmax(rewards.masked_fill(~mask, float("-inf")), dim=-1)
    target = torch.softmax((-distance / alpha).masked_fill(~mask, float("-inf")), dim=-1)
    return -(target * logp.masked_fill(~mask, 0.0)).sum(dim=-1).mean()


def constraint_loss(constraint_logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """The paper's constraint loss over candidates (B, M) labelled 0 (violator), 1 (best) or -1.

    Per scene: (sum of BCE(c, 0) over the violators + BCE(c_best, 1)) / (|violators| + 1); the mean
    over the scenes with at least one label (0 when no scene has one).
    """
    labelled = labels >= 0
    bce = F.binary_cross_entropy_with_logits(constraint_logits, (labels == BEST).to(constraint_logits.dtype),
                                             reduction="none")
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


def total_loss(out, inputs, gt: torch.Tensor, labels: torch.Tensor | None, weights: LossWeights,
               ) -> tuple[torch.Tensor, dict[str, float]]:
    """The weighted sum of every term of one forward pass, and each term's value.

    ``out`` is a ModelOutput with its teacher trajectory, ``inputs`` the ModelInput, ``gt`` (B, T, 4)
    the ground truth in the ego frame and ``labels`` (B, M) the constraint labels of the selected
    candidates (None: the variant trains no constraint head).
    """
    gt_end = gt[:, -1, :2]
    cls, offset = target_loss(out.target_logits, out.target_offsets, inputs.targets, inputs.target_mask, gt_end)
    motion = motion_loss(out.teacher_trajectory, gt)
    distance = trajectory_distance(out.trajectories.detach(), gt)
    reward = reward_loss(out.rewards, out.selected_mask, distance, weights.reward_alpha)
    parts = {"target_cls": cls, "target_offset": offset, "motion": motion, "reward": reward}
    total = weights.target * (cls + offset) + weights.motion * motion + weights.reward * reward
    if labels is not None:
        parts["constraint"] = constraint_loss(out.constraint_logits, labels)
        total = total + weights.constraint * parts["constraint"]
    if out.completion is not None:
        parts["node_completion"] = completion_loss(*out.completion)
        total = total + weights.node_completion * parts["node_completion"]
    return total, {k: float(v.detach()) for k, v in parts.items()}
