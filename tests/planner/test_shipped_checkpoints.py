"""The checkpoints that ship in planner/checkpoints/: one per variant, safe to load, and they plan."""

from dataclasses import replace

import numpy as np
import pytest

from planner.checkpoint import load_checkpoint, shipped_checkpoints
from planner.learned import LearnedPlanner
from planner.recovery import perturb_history
from planner.variants import VARIANTS
from sumo_scenarios.geometry import boxes_overlap
from tests.planner.scenes import EGO_SIZE, make_scene, straight_roadmap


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


# Issue 10: the shipped constraint checkpoint drives. Hand-made scenes on the straight road, where the
# right plan is obvious; eval/diagnose.py measures the same on logged scenes.
DRIVER = "collision+offroad+stuck"
SMOOTH_YAW_CHANGE_RADPS = 0.01
"""Mean step-to-step yaw-rate change allowed on a straight road (a constant-velocity expert has 0;
0.01 rad/s per 0.1 s step is a steering-wheel movement a passenger does not notice)."""


@pytest.fixture(scope="module")
def driver():
    return LearnedPlanner(shipped_checkpoints()[DRIVER])


def yaw_rates(traj, now):
    headings = np.unwrap(np.concatenate([[now[2]], traj[:, 2]]))
    return np.diff(headings) / 0.1


def test_on_a_straight_road_the_plan_starts_straight(driver):
    scene = make_scene(straight_roadmap(), ego=(20.0, -1.6, 0.0, 10.0))
    assert abs(yaw_rates(driver.plan(scene).trajectory, scene.ego_now)[0]) < 0.02


@pytest.mark.xfail(strict=True, reason="issue 10 open: the shipped checkpoint misses this (measured: a mean "
                   "yaw-rate change of 0.0102 rad/s per step, most of it in the last 0.5 s, where the end heading "
                   "term turns the plan onto the lane's heading)")
def test_on_a_straight_road_the_plan_steers_smoothly(driver):
    scene = make_scene(straight_roadmap(), ego=(20.0, -1.6, 0.0, 10.0))
    w = yaw_rates(driver.plan(scene).trajectory, scene.ego_now)
    assert np.abs(np.diff(w)).mean() < SMOOTH_YAW_CHANGE_RADPS


MISSED = "issue 10 open: the shipped checkpoint misses this (measured: {}); strict, so a checkpoint that passes flags it"


@pytest.mark.parametrize("rotation_deg", [
    10.0,
    pytest.param(-10.0, marks=pytest.mark.xfail(strict=True, reason=MISSED.format(
        "-10 deg ends at +1.3 deg but 0.52 m left of the lane centre; +10 deg ends at +0.1 deg and 0.01 m"))),
])
def test_a_car_turned_10_degrees_off_its_lane_plans_back_onto_it(driver, rotation_deg):
    scene = make_scene(straight_roadmap(), ego=(30.0, -1.6, 0.0, 10.0))
    bent = perturb_history(scene.ego_states, 0.0, np.radians(rotation_deg))
    end = driver.plan(replace(scene, ego_states=bent)).trajectory[-1]
    assert abs(np.degrees(end[2])) < 2.0  # the lane runs along +x
    assert abs(end[1] - (-1.6)) < 0.3


def test_a_standing_car_on_a_free_road_departs(driver):
    scene = make_scene(straight_roadmap(), ego=(20.0, -1.6, 0.0, 0.0))
    traj = driver.plan(scene).trajectory
    assert np.linalg.norm(traj[-1, :2] - scene.ego_now[:2]) >= 1.0


def test_the_plan_stops_before_a_car_standing_12_m_ahead(driver):
    ego = (40.0, -1.6, 0.0, 5.0)
    car = np.array([52.0, -1.6, 0.0, *EGO_SIZE])
    scene = make_scene(straight_roadmap(), ego=ego, agents=[("stopped", "car", car[0], car[1], 0.0, 0.0)])
    traj = driver.plan(scene).trajectory
    boxes = np.concatenate([traj[:, :3], np.tile(EGO_SIZE, (len(traj), 1))], axis=1)
    assert not boxes_overlap(boxes, car[None]).any()


def test_at_a_fork_the_plan_takes_the_routes_turn(driver):
    # 10 m before the branch that turns right off the straight road, at 9 m/s, the route turning onto it:
    # with the branch's points among its targets the checkpoint drove straight on.
    scene = make_scene(straight_roadmap(), ego=(90.0, -1.6, 0.0, 9.0), route=("E0_0", "B_0"))
    end = driver.plan(scene).trajectory[-1]
    assert end[1] < -10.0 and end[2] < -0.8  # on the branch, turned towards the south
