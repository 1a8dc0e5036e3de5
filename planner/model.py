"""The constraint-aware planner of the paper: VectorNet encoder, TNT targets, motion through a
kinematic bicycle, and two scoring streams (reward r, constraint c), in one readable file.

Pipeline (one scene, batched):

1. Polyline subgraph (VectorNet): three (Linear, LayerNorm, ReLU) layers over the flat vector list;
   after each, the max over the polyline is concatenated to every node. The max of the last layer is
   the polyline feature, L2-normalised as in VectorNet.
2. Global interaction graph: one self-attention layer over the polylines (feature + identifier, the
   minimum start coordinates of the polyline). The ego's row (polyline 0) is the scene embedding;
   its attention weights are returned so that the planner can say what it attended to.
3. Target selection (TNT): a logit and an offset (dx, dy) per candidate point; the top M targets by
   probability after distance-based suppression (NMS in target space).
4. Motion estimation: an MLP from [scene embedding, target, the ego's speed, acceleration and yaw
   rate] to the coefficients of smooth acceleration and yaw-rate polynomials that start at the
   ego's current controls (``control_basis``; ``basis_from_controls=False`` frees the first
   coefficient too, so that a plan can begin its turn at once: a pinned start lags the executed
   yaw rate by about a second in closed loop; or to T free values per control), squashed into the
   vehicle's limits and rolled out by the
   differentiable kinematic bicycle with its smoothing filter, from the ego's current state and
   current controls (ego frame). The stop candidates of the scene (planner.stops) join the M
   candidates, and a candidate that repeats an earlier one within ``duplicate_m`` is masked out
   (at standstill many targets give the same standing trajectory).
5. Reward and constraint MLPs over [scene embedding, trajectory] (``score_context="scene"``, the
   paper's) or over [scene embedding, trajectory embedding, what the trajectory attended to among
   the scene's polylines] (``"attention"``, the default: one 64-wide vector for the whole scene did
   not tell the constraint head where a stopped car stands along a candidate, issue 10);
   With ``gap_features`` both heads also see, per step, the candidate's smallest gap to the scene's
   agents moving on at their current velocity (``agent_gaps``): a collision is geometry that an
   MLP over flattened trajectories learned poorly (c ranked colliding and safe candidates alike on
   the jams, issue 10). c = sigmoid(.), and the selection probability P = c e^r / sum(c e^r) (the
   paper's Eq. 2).

Auxiliary (VectorNet, optional): node completion masks a fraction of polyline features and regresses
them from the global graph's output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from planner.gap_kernel import box_gaps
from planner.kinematics import SMOOTHING_TAU_S, BicycleLimits, bound_controls, rollout_with_controls
from planner.scene import DT_S, HORIZON_S
from planner.vectorize import (
    AGENT,
    COS,
    KIND_COLUMN,
    LENGTH,
    NUM_FEATURES,
    SIN,
    SPEED,
    SPEED_LIMIT,
    TIME,
    TYPE_COLUMN,
    WIDTH,
    X0,
    X1,
    Y0,
    Y1,
)

COORD_SCALE_M = 10.0
"""Network inputs carry positions in units of 10 m, so that a 60 m scene spans about +-6."""
SPEED_SCALE_MPS = 10.0
SIZE_SCALE_M = 5.0
ACCEL_SCALE_MPS2 = 3.0
SCORE_CONTEXTS = ("scene", "attention")
LEGACY_CONFIG = {"control_basis": 0, "basis_from_controls": True, "state_input": False, "filter_from_ego_controls": False, "duplicate_m": 0.0,
                 "score_context": "scene", "gap_features": False, "smoothing_tau_s": SMOOTHING_TAU_S}
"""What checkpoints written before these fields existed were trained with."""


@dataclass(frozen=True)
class ModelConfig:
    """Sizes of the network (paper and TNT defaults) and the vehicle it plans for."""

    num_features: int = NUM_FEATURES
    hidden: int = 64  # VectorNet width; the paper's MLPs have two hidden layers of 64
    subgraph_layers: int = 3
    horizon_steps: int = int(round(HORIZON_S / DT_S))
    dt_s: float = DT_S
    num_targets: int = 50  # TNT's M
    nms_threshold_m: float = 1.0
    node_completion: bool = False
    node_mask_fraction: float = 0.15  # VectorNet does not say; BERT's masking rate
    # The paper's control low-pass (SMOOTHING_TAU_S) on top of the basis made each new plan start
    # its turn again from the control the car has now, so the car turned late and left the road on
    # inD (docs/results.md, ninth round); the Bernstein basis is smooth on its own.
    smoothing_tau_s: float = 0.0
    control_basis: int = 5  # degree of the Bernstein polynomials the controls are made of; 0: one output per step
    basis_from_controls: bool = True  # the polynomials start at the ego's current controls (False: all coefficients free)
    state_input: bool = True  # the motion head sees the ego's speed, acceleration and yaw rate
    filter_from_ego_controls: bool = True  # the control filter starts at the ego's current controls
    duplicate_m: float = 0.2  # a candidate within this of an earlier one at every step is masked
    score_context: str = "attention"  # what the scoring heads see besides the trajectory: SCORE_CONTEXTS
    score_heads: int = 4  # attention heads of the "attention" context
    gap_features: bool = True  # the scoring heads also see each candidate's gaps to the agents (agent_gaps)
    limits: BicycleLimits = field(default_factory=BicycleLimits)

    def __post_init__(self):
        if (self.hidden < 1 or self.subgraph_layers < 1 or self.horizon_steps < 1 or self.num_targets < 1
                or not 0 <= self.control_basis < self.horizon_steps or self.score_context not in SCORE_CONTEXTS
                or self.score_heads < 1 or self.hidden % self.score_heads):
            raise ValueError(f"bad ModelConfig: {self}")
        if not 0.0 <= self.node_mask_fraction < 1.0:
            raise ValueError(f"node_mask_fraction must be in [0, 1), got {self.node_mask_fraction}")

    @staticmethod
    def from_dict(d: dict) -> ModelConfig:
        d = {**LEGACY_CONFIG, **d}
        d["limits"] = BicycleLimits(**d.get("limits", {}))
        return ModelConfig(**d)


@dataclass(frozen=True, eq=False)
class ModelInput:
    """A batch of vectorised scenes, padded per batch.

    The vectors of all scenes form one flat list; ``polyline`` numbers the polylines of the whole
    batch (0..P_total-1) and ``polyline_slot`` places each into the padded (B, P_max) layout, slot
    ``b * P_max`` holding scene b's ego.
    """

    vectors: torch.Tensor  # (V, F)
    polyline: torch.Tensor  # (V,) long
    polyline_slot: torch.Tensor  # (P_total,) long
    polyline_mask: torch.Tensor  # (B, P_max) bool
    targets: torch.Tensor  # (B, K_max, 2) ego frame, m
    target_mask: torch.Tensor  # (B, K_max) bool
    ego_speed: torch.Tensor  # (B,) m/s
    ego_controls: torch.Tensor  # (B, 2) current acceleration (m/s^2) and yaw rate (rad/s)
    stops: torch.Tensor  # (B, S, T, 4) stop candidates, ego frame

    @property
    def batch_size(self) -> int:
        return self.polyline_mask.shape[0]


@dataclass(frozen=True, eq=False)
class ModelOutput:
    """Everything the losses, the metrics and the planner read from one forward pass."""

    target_logits: torch.Tensor  # (B, K) masked with -inf
    target_offsets: torch.Tensor  # (B, K, 2) m
    selected: torch.Tensor  # (B, M) long, candidate index of each chosen target
    selected_mask: torch.Tensor  # (B, M) bool, False where a scene has fewer than M candidates
    target_points: torch.Tensor  # (B, M, 2) the chosen (refined) targets, ego frame
    trajectories: torch.Tensor  # (B, N, T, 4) ego frame: the M motion candidates, then the S stops
    controls: torch.Tensor  # (B, M, T, 2) acceleration and yaw rate the motion candidates apply
    candidate_mask: torch.Tensor  # (B, N) bool: a real candidate that repeats no earlier one
    rewards: torch.Tensor  # (B, N)
    constraint_logits: torch.Tensor  # (B, N)
    constraints: torch.Tensor  # (B, N) in [0, 1]; 1 where the variant has no constraint head
    probabilities: torch.Tensor  # (B, N), 0 at masked slots
    attention: torch.Tensor  # (B, P_max) the ego's attention over the scene's polylines
    teacher_trajectory: torch.Tensor | None  # (B, T, 4) the motion for the ground-truth target
    teacher_controls: torch.Tensor | None  # (B, T, 2)
    completion: tuple[torch.Tensor, torch.Tensor] | None  # (predicted, target) masked features


def mlp(in_dim: int, hidden: list[int], out_dim: int) -> nn.Sequential:
    """Linear -> LayerNorm -> ReLU per hidden layer, then a linear output."""
    layers: list[nn.Module] = []
    for h in hidden:
        layers += [nn.Linear(in_dim, h), nn.LayerNorm(h), nn.ReLU()]
        in_dim = h
    layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


class _ScatterMax(torch.autograd.Function):
    """The max over the rows of each group, with a backward that is one comparison and two index
    passes: torch's own scatter_reduce("amax") backward took about half of a training step (issue
    11: 205 ms per pooling call on a batch of 128 scenes, against 55 ms forward and backward here).
    The gradient of each group's max goes to the rows that reach it, split evenly among ties, as
    torch's does wherever the max is positive (at a max of 0 torch also counts the zero it starts
    from; those rows are ReLU outputs of 0, whose gradient ReLU drops either way)."""

    @staticmethod
    def forward(ctx, values: torch.Tensor, index: torch.Tensor, groups: int) -> torch.Tensor:
        out = values.new_zeros(groups, values.shape[1])
        out = out.scatter_reduce(0, index[:, None].expand_as(values), values, reduce="amax", include_self=False)
        ctx.save_for_backward(values, index, out)
        return out

    @staticmethod
    def backward(ctx, grad: torch.Tensor):
        values, index, out = ctx.saved_tensors
        hit = values == out.index_select(0, index)
        ties = torch.zeros_like(out).index_add_(0, index, hit.to(grad.dtype))
        return torch.where(hit, (grad / ties).index_select(0, index), 0.0), None, None


def scatter_max(values: torch.Tensor, index: torch.Tensor, groups: int) -> torch.Tensor:
    """(groups, D) max of ``values`` (N, D) over the rows of each group."""
    return _ScatterMax.apply(values, index, groups)


class PolylineSubgraph(nn.Module):
    """VectorNet's polyline subgraph over a flat vector list, pooled per polyline."""

    def __init__(self, in_dim: int, hidden: int, layers: int):
        super().__init__()
        dims = [in_dim] + [2 * hidden] * (layers - 1)
        self.encoders = nn.ModuleList(nn.Sequential(nn.Linear(d, hidden), nn.LayerNorm(hidden), nn.ReLU()) for d in dims)

    def forward(self, x: torch.Tensor, polyline: torch.Tensor, num_polylines: int) -> torch.Tensor:
        h = self.encoders[0](x)
        pooled = scatter_max(h, polyline, num_polylines)
        for enc in self.encoders[1:]:
            linear, norm, relu = enc
            # Linear([h, pooled[polyline]]) as W_h h + (W_p pooled)[polyline]: the pooled half is the
            # same for every node of a polyline, so it is multiplied once per polyline, not per vector.
            w_h, w_p = linear.weight.split(h.shape[1], dim=1)
            z = F.linear(h, w_h, linear.bias) + F.linear(pooled, w_p).index_select(0, polyline)
            h = relu(norm(z))
            pooled = scatter_max(h, polyline, num_polylines)
        # The max over [h, pooled] would repeat the pooled half: the last pool is the feature.
        return pooled


class GlobalGraph(nn.Module):
    """One self-attention layer over the polylines of each scene, returning its weights."""

    def __init__(self, in_dim: int, hidden: int):
        super().__init__()
        self.q = nn.Linear(in_dim, hidden)
        self.k = nn.Linear(in_dim, hidden)
        self.v = nn.Linear(in_dim, hidden)
        self.scale = 1.0 / math.sqrt(hidden)

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        scores = (self.q(x) @ self.k(x).transpose(1, 2)) * self.scale
        scores = scores.masked_fill(~mask[:, None, :], float("-inf"))
        attn = torch.softmax(scores, dim=-1)
        return attn @ self.v(x), attn


class CandidateAttention(nn.Module):
    """Each candidate's trajectory, embedded, attends over its scene's polylines (their subgraph
    features and positions): the scoring heads then see the agents and lanes the candidate passes,
    which the ego's one scene embedding blurs. Returns [trajectory embedding, attended] (B, M, 2H)."""

    def __init__(self, traj_dim: int, node_dim: int, hidden: int, heads: int):
        super().__init__()
        self.embed = mlp(traj_dim, [hidden], hidden)
        self.attend = nn.MultiheadAttention(hidden, heads, kdim=node_dim, vdim=node_dim, batch_first=True)

    def forward(self, trajectories: torch.Tensor, nodes: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        query = self.embed(trajectories)
        seen, _ = self.attend(query, nodes, nodes, key_padding_mask=~mask, need_weights=False)
        return torch.cat([query, seen], dim=-1)


GAP_CLIP_M = (-5.0, 20.0)
"""Gaps enter clipped to this range (beyond 20 m nothing is near) and in units of ``COORD_SCALE_M``."""


def agent_gaps(inp: ModelInput, trajectories: torch.Tensor, dt_s: float) -> torch.Tensor:
    """(B, N, T) the smallest gap (m) at each step between the candidates (B, N, T, 4, ego frame) and
    the agents of their scene, each moving on at its current velocity: in the agent's frame, the
    larger of the longitudinal and the lateral clearance between the two boxes (negative: they
    overlap; a car in the next lane is its lateral clearance away, not a collision), clipped to
    ``GAP_CLIP_M``. The agents' current states are their history vectors that end now (vectorize's
    ``TIME`` 0). No gradient flows through the gaps (planner.gap_kernel computes them)."""
    x = inp.vectors.detach().cpu().numpy()
    p_max = inp.polyline_mask.shape[1]
    scene = inp.polyline_slot.cpu().numpy()[inp.polyline.cpu().numpy()] // p_max
    now = (x[:, TIME] == 0) & (x[:, TYPE_COLUMN + AGENT] == 1)
    ego = now & (x[:, KIND_COLUMN] == 1)
    agents = now & ~ego
    ego_size = np.zeros((inp.batch_size, 2), dtype=np.float32)
    ego_size[scene[ego]] = x[ego][:, [LENGTH, WIDTH]]
    t = trajectories.shape[2]
    steps = (dt_s * torch.arange(1, t + 1, dtype=torch.float32)).numpy()
    xy = np.ascontiguousarray(trajectories[..., :2].detach().cpu().numpy(), dtype=np.float32)
    state = np.ascontiguousarray(x[agents][:, [X1, Y1, COS, SIN, SPEED, LENGTH, WIDTH]], dtype=np.float32)
    gaps = box_gaps(xy, state, scene[agents], ego_size, steps, *GAP_CLIP_M)
    return torch.from_numpy(gaps).to(device=trajectories.device, dtype=trajectories.dtype)


def greedy_keep(close: np.ndarray) -> np.ndarray:
    """(K,) which of K items, taken in order, are not ``close`` ((K, K) bool) to an earlier kept one:
    the greedy suppression of NMS and of repeated candidates."""
    keep = np.zeros(len(close), dtype=bool)
    blocked = np.zeros(len(close), dtype=bool)
    for i in range(len(close)):
        if not blocked[i]:
            keep[i] = True
            blocked |= close[i]
    return keep


def nms_select(points: np.ndarray, scores: np.ndarray, m: int, threshold_m: float) -> np.ndarray:
    """Indices of up to ``m`` points by descending score, skipping any within ``threshold_m`` of one
    already chosen; when fewer than ``m`` survive, the best suppressed ones fill up."""
    order = np.argsort(-scores, kind="stable")
    if len(order) <= m:
        return order
    ranked = points[order]
    close = ((ranked[:, None, :] - ranked[None, :, :]) ** 2).sum(-1) < threshold_m * threshold_m
    keep = greedy_keep(close)
    chosen = order[keep][:m]
    return np.concatenate([chosen, order[~keep][: m - len(chosen)]])


def bernstein_basis(degree: int, steps: int) -> torch.Tensor:
    """(degree + 1, steps) the Bernstein polynomials of ``degree`` at the control steps t = 1..T,
    time scaled to [0, 1] from now (t = 0) to the horizon: smooth controls from few coefficients,
    the first of which is the value at t = 0."""
    u = torch.arange(1, steps + 1, dtype=torch.float32) / steps
    return torch.stack([math.comb(degree, k) * u**k * (1 - u) ** (degree - k) for k in range(degree + 1)])


def distinct_candidates(trajectories: torch.Tensor, mask: torch.Tensor, threshold_m: float) -> torch.Tensor:
    """(B, N) ``mask`` without the candidates that stay within ``threshold_m`` of an earlier kept
    candidate at every step (positions of trajectories (B, N, T, 4)); 0 keeps every candidate."""
    if threshold_m <= 0:
        return mask
    xy = trajectories[..., :2].detach().cpu().numpy()
    real = mask.cpu().numpy()
    # Only pairs whose endpoints are that close can be close at every step: the full check runs on
    # those few, not on all (B, N, N, T) differences (150 ms of a 128-scene training forward).
    end = xy[:, :, -1]
    pair = (np.linalg.norm(end[:, :, None] - end[:, None], axis=-1) < threshold_m) & real[:, :, None] & real[:, None, :]
    b, i, j = np.nonzero(pair)
    close = np.zeros_like(pair)
    close[b, i, j] = np.linalg.norm(xy[b, i] - xy[b, j], axis=-1).max(axis=-1) < threshold_m
    keep = np.stack([greedy_keep(c) for c in close]) & real
    return torch.from_numpy(keep).to(mask.device)


def selection_probabilities(rewards: torch.Tensor, constraints: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """P = c e^r / sum(c e^r) over the unmasked candidates (..., N); the reward softmax where every c is 0.

    The torch twin of planner.plan.selection_probabilities.
    """
    r = rewards.masked_fill(~mask, float("-inf"))
    w = torch.exp(r - r.max(dim=-1, keepdim=True).values)
    cw = constraints.clamp(0.0, 1.0) * w
    total = cw.sum(dim=-1, keepdim=True)
    return torch.where(total > 0, cw / total.clamp(min=1e-30), w / w.sum(dim=-1, keepdim=True))


class ConstraintPlanner(nn.Module):
    """VectorNet + TNT + bicycle + reward and constraint heads (see the module docstring)."""

    def __init__(self, config: ModelConfig, use_constraint: bool = True):
        super().__init__()
        self.config = config
        self.use_constraint = use_constraint
        h, t = config.hidden, config.horizon_steps
        scale = torch.ones(config.num_features)
        scale[[X0, Y0, X1, Y1]] = 1.0 / COORD_SCALE_M
        scale[[SPEED, SPEED_LIMIT]] = 1.0 / SPEED_SCALE_MPS
        scale[[LENGTH, WIDTH]] = 1.0 / SIZE_SCALE_M
        self.register_buffer("input_scale", scale, persistent=False)
        self.subgraph = PolylineSubgraph(config.num_features, h, config.subgraph_layers)
        self.global_graph = GlobalGraph(h + 2, h)
        self.completion_head = mlp(h, [h], h) if config.node_completion else None
        self.target_head = mlp(h + 2, [h], 1)  # TNT: 2-layer MLPs for the logit and the offset
        self.offset_head = mlp(h + 2, [h], 2)
        outputs = t
        if config.control_basis:
            outputs = config.control_basis + (0 if config.basis_from_controls else 1)
        self.motion_head = mlp(h + 2 + (3 if config.state_input else 0), [h, h], 2 * outputs)
        if config.control_basis:
            self.register_buffer("basis", bernstein_basis(config.control_basis, t), persistent=False)
        traj_dim = 4 * t
        self.candidate_attention = None
        score_dim = h + traj_dim
        if config.score_context == "attention":
            self.candidate_attention = CandidateAttention(traj_dim, h + 2, h, config.score_heads)
            score_dim = 3 * h
        if config.gap_features:
            score_dim += t
        self.reward_head = mlp(score_dim, [h, h], 1)
        self.constraint_head = mlp(score_dim, [h, h], 1)

    # ------------------------------------------------------------------------------- stages
    def encode(self, inp: ModelInput, node_mask: torch.Tensor | None = None):
        """Scene embedding (B, H), the ego's attention (B, P_max), the polylines' input nodes
        (B, P_max, H + 2) and, with ``node_mask`` (P_total,), the completion pair (predicted, target)
        of the masked polylines."""
        b, p_max = inp.polyline_mask.shape
        p_total = inp.polyline_slot.shape[0]
        x = inp.vectors * self.input_scale
        feats = F.normalize(self.subgraph(x, inp.polyline, p_total), dim=-1)
        ident = -scatter_max(-x[:, X0:Y0 + 1], inp.polyline, p_total)  # min start coordinates
        nodes = feats if node_mask is None else feats.masked_fill(node_mask[:, None], 0.0)
        padded = nodes.new_zeros(b * p_max, nodes.shape[1] + 2)
        padded = padded.index_copy(0, inp.polyline_slot, torch.cat([nodes, ident], dim=-1)).view(b, p_max, -1)
        out, attn = self.global_graph(padded, inp.polyline_mask)
        completion = None
        if node_mask is not None and self.completion_head is not None:
            pred = self.completion_head(out.reshape(b * p_max, -1).index_select(0, inp.polyline_slot[node_mask]))
            completion = (pred, feats[node_mask].detach())
        return out[:, 0], attn[:, 0], padded, completion

    def motion(self, emb: torch.Tensor, targets: torch.Tensor, inp: ModelInput) -> tuple[torch.Tensor, torch.Tensor]:
        """Trajectories (B, M, T, 4) in the ego frame towards targets (B, M, 2), and the controls
        (B, M, T, 2) they apply."""
        cfg = self.config
        m = targets.shape[1]
        parts = [emb[:, None].expand(-1, m, -1), targets / COORD_SCALE_M]
        if cfg.state_input:
            state = torch.stack([inp.ego_speed / SPEED_SCALE_MPS, inp.ego_controls[:, 0] / ACCEL_SCALE_MPS2,
                                 inp.ego_controls[:, 1]], dim=-1)
            parts.append(state[:, None].expand(-1, m, -1))
        raw = self.motion_head(torch.cat(parts, dim=-1))
        k = raw.shape[-1] // 2
        accel, yaw_rate = bound_controls(raw[..., :k], raw[..., k:], limits=cfg.limits)
        if cfg.control_basis and cfg.basis_from_controls:
            # The polynomial starts at the current controls (clipped to the limits); the squashed
            # coefficients keep every value inside them (a Bernstein polynomial stays in the hull).
            lo = inp.ego_controls.new_tensor([-cfg.limits.max_decel_mps2, -cfg.limits.max_yaw_rate_radps])
            hi = inp.ego_controls.new_tensor([cfg.limits.max_accel_mps2, cfg.limits.max_yaw_rate_radps])
            now = inp.ego_controls.clamp(lo, hi)
            accel = torch.cat([now[:, None, None, 0].expand(-1, m, 1), accel], dim=-1)
            yaw_rate = torch.cat([now[:, None, None, 1].expand(-1, m, 1), yaw_rate], dim=-1)
        if cfg.control_basis:
            accel, yaw_rate = accel @ self.basis, yaw_rate @ self.basis
        state0 = torch.zeros(emb.shape[0], 1, 4, dtype=emb.dtype, device=emb.device)
        state0[:, 0, 3] = inp.ego_speed
        initial = None
        if cfg.filter_from_ego_controls:
            initial = (inp.ego_controls[:, None, 0], inp.ego_controls[:, None, 1])
        return rollout_with_controls(state0, accel, yaw_rate, cfg.dt_s, limits=cfg.limits,
                                     smoothing_tau_s=cfg.smoothing_tau_s, initial_controls=initial)

    def score(self, emb: torch.Tensor, nodes: torch.Tensor, inp: ModelInput,
              trajectories: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Rewards and constraint logits (B, M) of trajectories (B, M, T, 4) in the scenes of ``inp``,
        of embedding ``emb`` (B, H) and polyline nodes (B, P_max, H + 2)."""
        b, m = trajectories.shape[:2]
        tr = trajectories / trajectories.new_tensor([COORD_SCALE_M, COORD_SCALE_M, 1.0, SPEED_SCALE_MPS])
        tr = tr.reshape(b, m, -1)
        if self.candidate_attention is not None:
            tr = self.candidate_attention(tr, nodes, inp.polyline_mask)
        parts = [emb[:, None].expand(-1, m, -1), tr]
        if self.config.gap_features:
            with torch.no_grad():
                parts.append(agent_gaps(inp, trajectories, self.config.dt_s) / COORD_SCALE_M)
        x = torch.cat(parts, dim=-1)
        return self.reward_head(x).squeeze(-1), self.constraint_head(x).squeeze(-1)

    def select_targets(self, inp: ModelInput, logits: torch.Tensor, offsets: torch.Tensor):
        """Top-M targets per scene after NMS: (indices (B, M), mask (B, M), points (B, M, 2))."""
        m = self.config.num_targets
        refined = (inp.targets + offsets).detach()
        scores = logits.detach().cpu().numpy()
        pts = refined.cpu().numpy()
        counts = inp.target_mask.sum(dim=1).tolist()
        idx = np.zeros((len(counts), m), dtype=np.int64)
        mask = np.zeros((len(counts), m), dtype=bool)
        for i, k in enumerate(counts):
            sel = nms_select(pts[i, :k], scores[i, :k], m, self.config.nms_threshold_m)
            idx[i, : len(sel)] = sel
            mask[i, : len(sel)] = True
        idx_t = torch.from_numpy(idx).to(refined.device)
        points = torch.gather(refined, 1, idx_t[..., None].expand(-1, -1, 2))
        return idx_t, torch.from_numpy(mask).to(refined.device), points

    def node_mask(self, inp: ModelInput, generator: torch.Generator) -> torch.Tensor | None:
        """(P_total,) a random ``node_mask_fraction`` of the polylines to complete, never an ego."""
        if self.completion_head is None:
            return None
        p_max = inp.polyline_mask.shape[1]
        draw = torch.rand(inp.polyline_slot.shape[0], generator=generator).to(inp.polyline_slot.device)
        return (draw < self.config.node_mask_fraction) & (inp.polyline_slot % p_max != 0)

    # ------------------------------------------------------------------------------- forward
    def forward(self, inp: ModelInput, gt_target: torch.Tensor | None = None,
                node_mask: torch.Tensor | None = None) -> ModelOutput:
        """Plan for a batch. ``gt_target`` (B, 2) adds the teacher-forced motion of training;
        ``node_mask`` (P_total,) masks polylines for node completion."""
        emb, attention, nodes, completion = self.encode(inp, node_mask)
        k = inp.targets.shape[1]
        tfeat = torch.cat([emb[:, None].expand(-1, k, -1), inp.targets / COORD_SCALE_M], dim=-1)
        logits = self.target_head(tfeat).squeeze(-1).masked_fill(~inp.target_mask, float("-inf"))
        offsets = self.offset_head(tfeat) * COORD_SCALE_M
        selected, selected_mask, points = self.select_targets(inp, logits, offsets)
        motion, controls = self.motion(emb, points, inp)
        stops = inp.stops.to(motion.dtype)
        trajectories = torch.cat([motion, stops], dim=1)
        real = torch.cat([selected_mask, selected_mask.new_ones(stops.shape[:2])], dim=1)
        candidate_mask = distinct_candidates(trajectories, real, self.config.duplicate_m)
        rewards, c_logits = self.score(emb, nodes, inp, trajectories.detach())
        if self.use_constraint:
            constraints = torch.sigmoid(c_logits)
        else:
            constraints = torch.ones_like(rewards)
        probs = selection_probabilities(rewards, constraints, candidate_mask).masked_fill(~candidate_mask, 0.0)
        teacher = teacher_controls = None
        if gt_target is not None:
            teacher, teacher_controls = (x[:, 0] for x in self.motion(emb, gt_target[:, None], inp))
        return ModelOutput(logits, offsets, selected, selected_mask, points, trajectories, controls, candidate_mask,
                           rewards, c_logits, constraints, probs, attention, teacher, teacher_controls, completion)
