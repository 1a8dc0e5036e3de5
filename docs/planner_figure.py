"""Draw docs/img/planner_scene.png: one scene with the learned planner's candidates coloured by their
constraint value c, the chosen candidate, the expert's logged future and the ego's attention.

Needs matplotlib and SUMO's programs (it builds the tiny family). Without ``--checkpoint`` it first
trains the full variant briefly on the tiny recording (the figure is then only an illustration).

    .venv/bin/python docs/planner_figure.py [--checkpoint PATH] [--out docs/img/planner_scene.png]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import imageio.v3 as iio

from planner.learned import LearnedPlanner
from planner.scene import build_scene, history_from_log
from planner.train import TrainConfig, train
from sumo_scenarios.tiny import build_tiny
from sumo_scenarios.tracks import tracks_from_log

BRIEF_EPOCHS = 16


def draw(planner: LearnedPlanner, recording, scenario, time_s: float, out: Path) -> None:
    from eval.candidates import draw_scene_plan
    from eval.figures import figure_to_array, new_figure

    scene = build_scene(history_from_log(recording.log, time_s, 11), time_s=time_s, scenario=scenario,
                        roadmap=recording.roadmap)
    plan = planner.plan(scene)
    tracks = tracks_from_log(recording.log, time_s, time_s + 3.0, 0.1)
    expert = tracks.states[tracks.index(scenario.ego_id), 1:, :2]
    fig = new_figure(7.0, 7.0)
    ax = fig.add_subplot(1, 1, 1)
    segs = draw_scene_plan(ax, scene, plan, f"{scenario.id}, t = {time_s:.1f} s, {len(plan.candidates)} candidates",
                           expert, ahead_m=25.0)
    fig.colorbar(segs, ax=ax, fraction=0.04, label="constraint value c")
    out.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(out, figure_to_array(fig))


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
