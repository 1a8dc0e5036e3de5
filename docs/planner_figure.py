"""Draw docs/img/planner_scene.png: one scene with the learned planner's candidates coloured by their
constraint value c, the chosen candidate and the expert's logged future.

Needs matplotlib and SUMO's programs (it builds the tiny family). Without ``--checkpoint`` it first
trains the full variant briefly on the tiny recording (the figure is then only an illustration).

    .venv/bin/python docs/planner_figure.py [--checkpoint PATH] [--out docs/img/planner_scene.png]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from planner.learned import LearnedPlanner
from planner.scene import build_scene, history_from_log
from planner.train import TrainConfig, train
from sumo_scenarios.geometry import box_corners
from sumo_scenarios.tiny import build_tiny
from sumo_scenarios.tracks import tracks_from_log

BRIEF_EPOCHS = 16
VIEW_M = 35.0
AHEAD_M = 25.0


def draw(planner: LearnedPlanner, recording, scenario, time_s: float, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    roadmap = recording.roadmap
    scene = build_scene(history_from_log(recording.log, time_s, 11), time_s=time_s, scenario=scenario, roadmap=roadmap)
    plan = planner.plan(scene)
    tracks = tracks_from_log(recording.log, time_s, time_s + 3.0, 0.1)
    expert = tracks.states[tracks.index(scenario.ego_id), 1:, :2]

    fig, ax = plt.subplots(figsize=(7, 7), dpi=110)
    area = roadmap.drivable_area
    for poly in getattr(area, "geoms", [area]):
        ax.fill(*poly.exterior.xy, color="0.92", zorder=0)
    for lane in roadmap.drivable_lanes():
        ax.plot(lane.shape[:, 0], lane.shape[:, 1], color="0.75", lw=0.6, ls="--", zorder=1)
    boxes = [(np.concatenate([scene.ego_box]), "tab:red")]
    boxes += [(b, "tab:blue") for b in scene.agents.boxes_now() if np.isfinite(b).all()]
    for box, color in boxes:
        c = box_corners(box)
        ax.fill(c[:, 0], c[:, 1], color=color, alpha=0.8, zorder=3)
    order = np.argsort(plan.constraints)
    segs = LineCollection([plan.candidates[i, :, :2] for i in order], cmap="RdYlGn", norm=plt.Normalize(0, 1),
                          linewidths=1.2, zorder=2)
    segs.set_array(plan.constraints[order])
    ax.add_collection(segs)
    ax.plot(*plan.trajectory[:, :2].T, color="black", lw=2.5, zorder=4, label="chosen (argmax P)")
    ax.plot(*expert.T, color="magenta", lw=2.0, ls=":", zorder=5, label="expert (log)")
    fig.colorbar(segs, ax=ax, fraction=0.04, label="constraint value c")
    # Centre the view ahead of the ego, where the candidates are.
    x, y, h = scene.ego_now[:3]
    x, y = x + AHEAD_M * np.cos(h), y + AHEAD_M * np.sin(h)
    ax.set_xlim(x - VIEW_M, x + VIEW_M)
    ax.set_ylim(y - VIEW_M, y + VIEW_M)
    ax.set_aspect("equal")
    ax.legend(loc="upper left")
    ax.set_title(f"{scenario.id}, t = {time_s:.1f} s, {len(plan.candidates)} candidates")
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, bbox_inches="tight")
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", type=Path, default=None)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "img" / "planner_scene.png")
    ap.add_argument("--scenario", type=int, default=3, help="index of the tiny recording's scenario")
    ap.add_argument("--after-s", type=float, default=5.0, help="seconds after the scenario's start")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rec = build_tiny(Path(tmp) / "cache")[0]
        ck = args.checkpoint
        if ck is None:
            config = TrainConfig(out_dir=str(Path(tmp) / "run"), epochs=BRIEF_EPOCHS, batch_size=16, progress=False)
            ck = train(config, [(rec, sc) for sc in rec.scenarios])
        sc = rec.scenarios[args.scenario]
        draw(LearnedPlanner(ck), rec, sc, sc.start_s + args.after_s, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
