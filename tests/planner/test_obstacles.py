import numpy as np
import pytest

from planner.obstacles import (
    OBSTACLE_ID,
    OBSTACLE_SIZE_M,
    ObstacleConfig,
    beside,
    blocks_nothing,
    place_obstacle,
    stays_behind,
    with_obstacle,
)
from planner.scene import StateHistory
from tests.planner.scenes import constant_history

DT = 0.1
EGO_SIZE = np.array([4.5, 1.8])


def straight_future(speed=10.0, steps=30):
    t = DT * np.arange(1, steps + 1)
    return np.stack([20.0 + speed * t, np.full(steps, -1.6), np.zeros(steps), np.full(steps, speed)], axis=1)


def test_the_car_stands_on_the_logged_path_between_the_nearest_stoppable_point_and_the_path_end():
    now = np.array([20.0, -1.6, 0.0, 10.0])
    config = ObstacleConfig()
    near = place_obstacle(now, straight_future(), 4.5, config, 0.0)
    far = place_obstacle(now, straight_future(), 4.5, config, 1.0)
    gap = (near[0] - OBSTACLE_SIZE_M[0] / 2) - (now[0] + 4.5 / 2)  # front of the ego to the car's rear
    assert gap == pytest.approx(10.0**2 / (2 * 3.5) + config.min_gap_m)
    assert far[0] + OBSTACLE_SIZE_M[0] / 2 == pytest.approx(50.0)  # its front at the end of the 3 s path
    assert near[1] == pytest.approx(-1.6) and near[2] == pytest.approx(0.0)


def test_a_slow_ego_meets_a_car_just_ahead_on_its_path_continued():
    # Creeping at 0.5 m/s the log drives 1.5 m: the car stands within the close range past the
    # nearest placement, beyond the end of the logged path (continued straight).
    config = ObstacleConfig()
    now = np.array([20.0, -1.6, 0.0, 0.5])
    gaps = [(place_obstacle(now, straight_future(0.5), 4.5, config, u)[0] - OBSTACLE_SIZE_M[0] / 2) - (20.0 + 4.5 / 2)
            for u in (0.0, 1.0)]
    braking = 0.5**2 / (2 * 3.5)
    assert gaps == pytest.approx([braking + config.min_gap_m, braking + config.min_gap_m + config.close_range_m])
    assert place_obstacle(now, straight_future(0.1), 4.5, config, 0.5) is None  # a log that hardly moves
    # The placements before the close range: none where the log does not drive through the car.
    legacy = ObstacleConfig(min_gap_m=2.0, close_range_m=0.0)
    assert place_obstacle(np.array([20.0, -1.6, 0.0, 3.0]), straight_future(3.0), 4.5, legacy, 0.5) is None
    assert place_obstacle(np.array([20.0, -1.6, 0.0, 3.0]), straight_future(3.0), 4.5, config, 0.5) is not None


def test_a_placement_on_another_agent_is_refused_and_a_clear_one_joins_the_history():
    h = constant_history(20.0, -1.6, 0.0, 10.0)
    leader = constant_history(40.0, -1.6, 0.0, 0.0)
    hist = StateHistory(("ego", "lead"), ("car", "car"), np.stack([h, leader]), np.tile(EGO_SIZE, (2, 1)),
                        np.ones((2, len(h)), dtype=bool))
    no_future = np.zeros((0, 30, 5))
    assert not blocks_nothing(np.array([41.0, -1.6, 0.0, 4.5, 1.8]), hist, 0, no_future)
    clear = np.array([30.0, -1.6, 0.0, 4.5, 1.8])
    assert blocks_nothing(clear, hist, 0, no_future)
    later = np.tile([30.0, -1.0, 0.0, 4.5, 1.8], (1, 30, 1))  # an agent that will stand there
    assert not blocks_nothing(clear, hist, 0, later)
    grown = with_obstacle(hist, clear)
    assert grown.ids == ("ego", "lead", OBSTACLE_ID) and grown.valid.all()
    np.testing.assert_allclose(grown.states[2], np.tile([30.0, -1.6, 0.0, 0.0], (len(h), 1)))


def test_a_target_must_stay_behind_the_car_with_room_to_stop():
    car = np.array([50.0, -1.6, 0.0, 4.5, 1.8])
    through = straight_future()  # ends at x = 50 m, inside the car
    assert not stays_behind(through, car, EGO_SIZE, 3.5)
    slow = through.copy()
    slow[:, 0] = np.linspace(20.5, 35.0, 30)
    slow[:, 3] = 0.0
    assert stays_behind(slow, car, EGO_SIZE, 3.5)
    slow[-1, 3] = 10.0  # 10.5 m short of the car at 10 m/s: 14.3 m needed at 3.5 m/s^2
    assert not stays_behind(slow, car, EGO_SIZE, 3.5)


def test_obstacle_samples_stop_behind_a_car_the_labels_see(tiny_recording):
    from dataclasses import replace

    from planner.dataset import DataConfig, build_dataset
    from planner.obstacles import ObstacleConfig
    from planner.recovery import RecoveryConfig

    pairs = [(tiny_recording, sc) for sc in tiny_recording.scenarios[:4]]
    plain = DataConfig(recovery=RecoveryConfig(fraction=0.0), obstacles=ObstacleConfig(fraction=0.0))
    base = build_dataset(pairs, plain)
    ds = build_dataset(pairs, replace(plain, obstacles=ObstacleConfig(fraction=1.0, beside_fraction=0.0)))
    extra = len(ds) - len(base)
    assert extra > 0
    obstacle = np.flatnonzero(ds.a["perturbed"])
    assert len(obstacle) == extra
    for i in obstacle:
        boxes = ds.agent_boxes(i)
        standing = boxes[-1]  # the car the sample added, the same box at every step
        assert np.allclose(standing, standing[0]) and tuple(standing[0, 3:]) == pytest.approx(OBSTACLE_SIZE_M)
        gt = ds.a["gt"][i]
        assert gt[-1, 3] < gt[0, 3]  # the target brakes


def test_a_car_beside_the_path_stands_its_clearance_away_from_a_passing_ego():
    box = np.array([30.0, -1.6, np.pi / 2, 4.5, 1.8])  # heading north
    left = beside(box, 1.8, 0.5, 1.0)
    np.testing.assert_allclose(left, [30.0 - 2.3, -1.6, np.pi / 2, 4.5, 1.8], atol=1e-12)  # left of north is west
    right = beside(box, 1.8, 0.5, -1.0)
    assert right[0] == pytest.approx(32.3)


def test_beside_samples_keep_the_logged_future_past_a_car_that_stands_clear_of_it(tiny_recording):
    from dataclasses import replace

    from planner.dataset import DataConfig, build_dataset
    from planner.recovery import RecoveryConfig
    from planner.vectorize import states_to_map_frame
    from sumo_scenarios.geometry import boxes_overlap

    pairs = [(tiny_recording, sc) for sc in tiny_recording.scenarios[:4]]
    plain = DataConfig(recovery=RecoveryConfig(fraction=0.0), obstacles=ObstacleConfig(fraction=0.0))
    base = build_dataset(pairs, plain)
    ds = build_dataset(pairs, replace(plain, obstacles=ObstacleConfig(fraction=1.0, beside_fraction=1.0)))
    added = np.flatnonzero(ds.a["perturbed"])
    assert len(added) > 0 and len(ds) == len(base) + len(added)
    logged = {tuple(np.round(base.a["gt"][i].ravel(), 6)) for i in range(len(base))}
    for i in added:
        gt = ds.a["gt"][i]
        assert tuple(np.round(gt.ravel(), 6)) in logged  # the log is the target
        car = ds.agent_boxes(i)[-1, 0]  # map frame, as the labels read it
        path = states_to_map_frame(gt.astype(float), ds.a["ego_pose"][i])
        ego = np.concatenate([path[:, :3], np.tile(ds.a["ego_size"][i], (len(gt), 1))], axis=1)
        assert not boxes_overlap(ego, car[None]).any()
