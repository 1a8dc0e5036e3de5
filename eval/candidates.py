"""Open-loop views of a learned planner on logged scenes: every candidate's reward, constraint value
and actual violations (the paper's figure of high-scoring but unsafe trajectories), and one scene drawn
with the candidates and the ego's attention over the other agents."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from bridge.metrics import agent_boxes
from eval.figures import figure_to_array, new_figure
from planner.dataset import PlannerDataset
from planner.labels import LabelKinds, constraint_labels
from planner.learned import LearnedPlanner
from planner.plan import Plan
from planner.scene import Scene, build_scene, history_from_log
from planner.train import auroc, label_batch
from sumo_scenarios.geometry import box_corners
from sumo_scenarios.tracks import tracks_from_log

ALL_KINDS = LabelKinds(collision=True, offroad=True, stuck=True)
"""Candidates are judged on every constraint kind, whichever kinds trained the planner."""
BATCH = 64


@dataclass(frozen=True)
class CandidateScores:
    """Every candidate of a set of scenes (flat arrays, one entry per candidate)."""

    scene: np.ndarray  # scene index
    reward_gap: np.ndarray  # r - max r of its scene (0 for the scene's highest-reward candidate)
    constraint: np.ndarray  # c (1 everywhere for the baseline)
    violating: np.ndarray  # collides, leaves the map or is stuck against the log
    reward_top: np.ndarray  # the scene's highest-reward candidate
    chosen: np.ndarray  # the scene's most probable candidate (argmax P)

    @property
    def scenes(self) -> int:
        return int(self.scene.max()) + 1 if len(self.scene) else 0

    def summary(self) -> dict[str, float]:
        """Shares of scenes whose highest-reward or chosen candidate violates, and how well c separates
        violating from safe candidates (AUROC of 1 - c for violation)."""
        n = max(self.scenes, 1)
        return {
            "scenes": float(self.scenes),
            "candidates": float(len(self.scene)),
            "violating_candidates_pct": 100.0 * float(self.violating.mean()) if len(self.scene) else float("nan"),
            "reward_top_violates_pct": 100.0 * float((self.reward_top & self.violating).sum()) / n,
            "chosen_violates_pct": 100.0 * float((self.chosen & self.violating).sum()) / n,
            "constraint_auroc": auroc(1.0 - self.constraint, self.violating.astype(np.int64)),
        }


def score_candidates(planner: LearnedPlanner, dataset: PlannerDataset, indices: Sequence[int]) -> CandidateScores:
    """Run ``planner``'s network on the samples ``indices`` of ``dataset`` and label its candidates."""
    parts: dict[str, list[np.ndarray]] = {k: [] for k in CandidateScores.__dataclass_fields__}
    offset = 0
    with torch.inference_mode():
        for lo in range(0, len(indices), BATCH):
            batch = dataset.batch(list(indices[lo: lo + BATCH]))
            out = planner.model(batch.inputs)
            _, violations = label_batch(out, batch, ALL_KINDS)
            for b, v in enumerate(violations):
                keep = out.candidate_mask[b]
                n = int(keep.sum())
                r = out.rewards[b, keep].double().numpy()
                p = out.probabilities[b, keep].double().numpy()
                parts["scene"].append(np.full(n, offset + b))
                parts["reward_gap"].append(r - r.max())
                parts["constraint"].append(out.constraints[b, keep].double().numpy())
                parts["violating"].append(v.any)
                parts["reward_top"].append(np.arange(n) == int(r.argmax()))
                parts["chosen"].append(np.arange(n) == int(p.argmax()))
            offset += len(violations)
    return CandidateScores(**{k: np.concatenate(v) if v else np.zeros(0) for k, v in parts.items()})


def constraint_reward_figure(scores: CandidateScores, title: str) -> np.ndarray:
    """Constraint value c against the reward gap of every candidate, safe ones green and violating
    ones red; the highest-reward candidates that violate (what a reward-only planner would drive) ringed."""
    fig = new_figure(6.4, 4.6)
    ax = fig.add_subplot(1, 1, 1)
    safe = ~scores.violating
    ax.scatter(scores.reward_gap[safe], scores.constraint[safe], s=4, alpha=0.25, color="tab:green",
               label="safe", rasterized=True)
    ax.scatter(scores.reward_gap[~safe], scores.constraint[~safe], s=4, alpha=0.35, color="tab:red",
               label="collides / off map / stuck", rasterized=True)
    trap = scores.reward_top & scores.violating
    ax.scatter(scores.reward_gap[trap], scores.constraint[trap], s=36, facecolors="none", edgecolors="black",
               label="highest reward of its scene, but violating")
    s = scores.summary()
    ax.set_xlabel("reward r - max r of the scene")
    ax.set_ylabel("constraint value c")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(f"{title}\n{int(s['scenes'])} scenes: the top-reward candidate violates in "
                 f"{s['reward_top_violates_pct']:.1f}%, the chosen (argmax P) in {s['chosen_violates_pct']:.1f}%",
                 fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return figure_to_array(fig)


@dataclass(frozen=True, eq=False)
class SnapshotScene:
    """A logged scene planned by two planners, and whether each chosen trajectory violates."""

    scene: Scene
    expert_xy: np.ndarray  # (T, 2) the ego's logged future
    plans: tuple[Plan, Plan]
    violates: tuple[bool, bool]


def _snapshot(recording, scenario, time_s: float, planners: Sequence[LearnedPlanner]) -> SnapshotScene | None:
    scene = build_scene(history_from_log(recording.log, time_s, 11), time_s=time_s, scenario=scenario,
                        roadmap=recording.roadmap)
    tracks = tracks_from_log(recording.log, time_s, time_s + 3.0, 0.1)
    if scenario.ego_id not in tracks.ids or not tracks.valid[tracks.index(scenario.ego_id)].all():
        return None
    e = tracks.index(scenario.ego_id)
    others = [i for i in range(len(tracks.ids)) if i != e]
    boxes = agent_boxes(tracks.states[others, 1:], tracks.valid[others, 1:], tracks.sizes[others])
    plans = tuple(p.plan(scene) for p in planners)
    violates = []
    for plan in plans:
        v = constraint_labels(plan.trajectory[None], tracks.states[e, 1:], scene.ego_now[:2], scene.ego_size, boxes,
                              recording.roadmap.drivable_area, ALL_KINDS)
        violates.append(bool(v.any[0]))
    return SnapshotScene(scene, tracks.states[e, 1:, :2], plans, tuple(violates))


def find_snapshot(pairs, baseline: LearnedPlanner, constrained: LearnedPlanner,
                  after_s: Sequence[float] = (1.0, 3.0, 5.0)) -> SnapshotScene | None:
    """The first scene (scenarios in order, ``after_s`` seconds into each) where the baseline's chosen
    trajectory violates and the constrained planner's does not; else the scene with most agents."""
    fallback = None
    for rec, sc in pairs:
        for dt in after_s:
            if sc.start_s + dt + 3.0 > sc.end_s:
                continue
            snap = _snapshot(rec, sc, sc.start_s + dt, (baseline, constrained))
            if snap is None:
                continue
            if snap.violates[0] and not snap.violates[1]:
                return snap
            if fallback is None or len(snap.scene.agents.ids) > len(fallback.scene.agents.ids):
                fallback = snap
    return fallback


def draw_scene_plan(ax, scene: Scene, plan: Plan, title: str, expert_xy: np.ndarray | None = None,
                    view_m: float = 35.0, ahead_m: float = 20.0):
    """One scene on ``ax``: the drivable area, the agents shaded by the ego's attention (darker is
    more attended) with the two most attended circled (larger is more), the candidates coloured by c,
    the chosen trajectory and the logged expert future. Returns the candidates' LineCollection."""
    from matplotlib import colormaps
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize
    from matplotlib.patches import Circle

    from eval.render import attention_radius_m

    area = scene.roadmap.drivable_area
    for poly in getattr(area, "geoms", [area]):
        ax.fill(*poly.exterior.xy, color="0.92", zorder=0)
    for lane in scene.roadmap.drivable_lanes():
        ax.plot(lane.shape[:, 0], lane.shape[:, 1], color="0.8", lw=0.5, ls="--", zorder=1)
    weights = dict(zip(plan.attention_ids, plan.attention, strict=True)) if plan.attention is not None else {}
    agent_w = np.array([weights.get(a, 0.0) for a in scene.agents.ids])
    top = float(agent_w.max()) if len(agent_w) and agent_w.max() > 0 else 1.0
    blues = colormaps["Blues"]
    boxes = scene.agents.boxes_now()
    for box, w in zip(boxes, agent_w, strict=True):
        if np.isfinite(box).all():
            c = box_corners(box)
            ax.fill(c[:, 0], c[:, 1], color=blues(0.25 + 0.75 * w / top), ec="navy", lw=0.5, zorder=3)
    for i in np.argsort(-agent_w)[:2]:
        if agent_w[i] > 0 and np.isfinite(boxes[i]).all():
            ax.add_patch(Circle(boxes[i, :2], attention_radius_m(float(agent_w[i]), top), fill=False,
                                ec="purple", lw=1.5, zorder=6))
    c = box_corners(scene.ego_box)
    ax.fill(c[:, 0], c[:, 1], color="tab:red", zorder=3)
    order = np.argsort(plan.constraints)
    segs = LineCollection([plan.candidates[i, :, :2] for i in order], cmap="RdYlGn", norm=Normalize(0, 1),
                          linewidths=1.0, zorder=2)
    segs.set_array(plan.constraints[order])
    ax.add_collection(segs)
    ax.plot(*plan.trajectory[:, :2].T, color="black", lw=2.2, zorder=4, label="chosen (argmax P)")
    if expert_xy is not None:
        ax.plot(*expert_xy.T, color="magenta", lw=1.8, ls=":", zorder=5, label="expert (log)")
    x, y, h = scene.ego_now[:3]
    x, y = x + ahead_m * np.cos(h), y + ahead_m * np.sin(h)
    ax.set_xlim(x - view_m, x + view_m)
    ax.set_ylim(y - view_m, y + view_m)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.legend(loc="upper left", fontsize=7)
    ax.set_title(title, fontsize=9)
    return segs


def attention_figure(snapshots: Sequence[SnapshotScene], labels: tuple[str, str]) -> np.ndarray:
    """One row per snapshot: the scene as each of the two planners planned it, side by side."""
    fig = new_figure(10.0, 4.8 * len(snapshots))
    segs = None
    for row, snap in enumerate(snapshots):
        for col in range(2):
            ax = fig.add_subplot(len(snapshots), 2, 2 * row + col + 1)
            verdict = "violates" if snap.violates[col] else "safe"
            segs = draw_scene_plan(ax, snap.scene, snap.plans[col],
                                   f"{labels[col]}: chosen {verdict}\n{snap.scene.scenario_id}, t = {snap.scene.time_s:.1f} s",
                                   snap.expert_xy)
    if segs is not None:
        fig.colorbar(segs, ax=fig.axes, fraction=0.03, label="constraint value c")
    return figure_to_array(fig)
