"""Golden outputs of the planners on fixed hand-built scenes, so that a faster implementation can be
checked against what the code gave before it (issue 11: plans stay identical where the maths is
unchanged).

``python -m tests.planner.golden`` rewrites ``tests/planner/golden/plans.npz`` from the current code;
do that only when a planner's maths changes on purpose, and say so in the commit.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from planner.checkpoint import shipped_checkpoints
from planner.scene import Scene
from planner.synthetic import busy_scene, make_scene
from sumo_scenarios.handmade import intersection_roadmap, straight_roadmap

GOLDEN_FILE = Path(__file__).parent / "golden" / "plans.npz"
LEARNED_VARIANT = "collision+offroad+stuck"
STOP_STEPS = 30


def golden_scenes() -> dict[str, Scene]:
    """Straight-road situations with an obvious answer, and the busy intersection three ways."""
    road, cross = straight_roadmap(), intersection_roadmap()
    return {
        "free": make_scene(road, ego=(20.0, -1.6, 0.0, 10.0)),
        "leader": make_scene(road, ego=(20.0, -1.6, 0.0, 10.0), agents=[("a", "car", 45.0, -1.6, 0.0, 6.0)]),
        "stopped": make_scene(road, ego=(40.0, -1.6, 0.0, 5.0), agents=[("s", "car", 52.0, -1.6, 0.0, 0.0)]),
        "offset": make_scene(road, ego=(30.0, -0.8, 0.1, 8.0),
                             agents=[("n", "car", 50.0, 1.6, 0.0, 12.0), ("b", "truck", 10.0, -1.6, 0.0, 11.0)]),
        "standing": make_scene(road, ego=(20.0, -1.6, 0.0, 0.0)),
        "branch": make_scene(road, ego=(80.0, -1.6, 0.0, 9.0), route=("E0_0", "B_0"),
                             agents=[("c", "car", 104.0, -4.0, -0.8, 4.0), ("d", "car", 120.0, -1.6, 0.0, 8.0)]),
        "busy-straight": busy_scene(cross),
        "busy-right": busy_scene(cross, seed=2, route=("Win_1", ":J_WS1", "Sout_1")),
        "dense-left": busy_scene(cross, n_agents=60, seed=1, route=("Win_1", ":J_WN1", "Nout_1")),
    }


def planner_outputs(scene: Scene, learned) -> dict[str, np.ndarray]:
    """Every output the planners and the vectorisation give on ``scene``, by name."""
    from planner.rules.idm import IDMPlanner
    from planner.rules.pdm import PDMPlanner
    from planner.stops import stop_candidates
    from planner.vectorize import VectorizeConfig, vectorize

    out: dict[str, np.ndarray] = {"idm": IDMPlanner().plan(scene).candidates}
    pdm = PDMPlanner().plan(scene)
    out |= {"pdm": pdm.candidates, "pdm_rewards": pdm.rewards, "pdm_constraints": pdm.constraints,
            "pdm_chosen": np.array(pdm.chosen)}
    out["stops"] = stop_candidates(scene, STOP_STEPS)
    sv = vectorize(scene, VectorizeConfig())  # with stop candidates (the shipped checkpoints predate them)
    out |= {"vectors": sv.vectors, "polyline": sv.polyline, "polyline_ids": np.array(sv.polyline_ids),
            "polyline_types": sv.polyline_types, "targets": sv.targets, "vector_stops": sv.stops,
            "controls": np.array([sv.ego_accel_mps2, sv.ego_yaw_rate_radps])}
    plan = learned.plan(scene)
    out |= {"learned": plan.candidates, "learned_rewards": plan.rewards, "learned_constraints": plan.constraints,
            "learned_chosen": np.array(plan.chosen), "learned_attention": plan.attention,
            "learned_driven": plan.trajectory}
    return out


def golden_outputs() -> dict[str, np.ndarray]:
    """``planner_outputs`` of every golden scene, keyed ``<scene>/<output>``."""
    from planner.learned import LearnedPlanner

    learned = LearnedPlanner(shipped_checkpoints()[LEARNED_VARIANT])
    return {f"{name}/{key}": value for name, scene in golden_scenes().items()
            for key, value in planner_outputs(scene, learned).items()}


def main() -> int:
    GOLDEN_FILE.parent.mkdir(exist_ok=True)
    np.savez_compressed(GOLDEN_FILE, **golden_outputs())
    print(f"wrote {GOLDEN_FILE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
