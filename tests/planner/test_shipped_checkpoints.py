"""The checkpoints that ship in planner/checkpoints/: one per variant, safe to load, and they plan."""

import numpy as np
import pytest

from planner.checkpoint import load_checkpoint, shipped_checkpoints
from planner.learned import LearnedPlanner
from planner.variants import VARIANTS
from tests.planner.scenes import make_scene, straight_roadmap


def test_every_variant_ships_a_seed_zero_checkpoint_without_optimiser_state():
    shipped = shipped_checkpoints()
    assert sorted(shipped) == sorted(VARIANTS)
    for variant, path in shipped.items():
        ck = load_checkpoint(path)
        assert ck["variant"] == variant and ck["train_config"]["seed"] == 0
        assert "optimizer_state" not in ck
        assert path.stat().st_size < 1_000_000


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_a_shipped_checkpoint_plans_along_a_straight_road(variant):
    planner = LearnedPlanner(shipped_checkpoints()[variant])
    scene = make_scene(straight_roadmap(), ego=(20.0, -1.6, 0.0, 8.0))
    plan = planner.plan(scene)
    assert plan.probabilities.sum() == pytest.approx(1.0)
    # A trained planner drives on and keeps its lane (an untrained one strays more than a metre).
    assert plan.trajectory[-1, 0] - scene.ego_now[0] > 5.0
    assert np.abs(plan.trajectory[:, 1] - scene.ego_now[1]).max() < 0.6
