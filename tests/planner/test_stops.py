import numpy as np

from planner.stops import STOP_DECELS_MPS2, stop_candidates
from sumo_scenarios.geometry import boxes_overlap
from tests.planner.scenes import EGO_SIZE, make_scene, straight_roadmap


def test_stop_candidates_stop_before_a_standing_car_and_brake_at_each_deceleration():
    car = np.array([60.0, -1.6, 0.0, *EGO_SIZE])
    scene = make_scene(straight_roadmap(), ego=(40.0, -1.6, 0.0, 8.0), agents=[("car", "car", 60.0, -1.6, 0.0, 0.0)])
    stops = stop_candidates(scene, 30)
    assert stops.shape == (1 + len(STOP_DECELS_MPS2), 30, 4)
    boxes = np.concatenate([stops[0, :, :3], np.tile(EGO_SIZE, (30, 1))], axis=1)
    assert not boxes_overlap(boxes, car[None]).any()
    assert stops[0, -1, 3] < 2.0 and (np.diff(stops[0, :, 3]) <= 1e-9).all()  # braking all the way
    # The harder the braking, the shorter the way; all stay on the lane centre.
    travelled = stops[1:, -1, 0] - 40.0
    assert (np.diff(travelled) < 0).all()
    assert np.abs(stops[..., 1] + 1.6).max() < 0.05


def test_a_standing_ego_has_standing_stop_candidates():
    scene = make_scene(straight_roadmap(), ego=(40.0, -1.6, 0.0, 0.0))
    stops = stop_candidates(scene, 30)
    assert np.abs(stops[1:, :, 3]).max() < 1e-6


def test_the_follow_candidate_drives_on_along_the_lane_behind_a_slower_car():
    free = make_scene(straight_roadmap(), ego=(40.0, -1.6, 0.0, 8.0))
    stops = stop_candidates(free, 30)
    follow = stop_candidates(free, 30, follow=True)
    assert follow.shape == (2 + len(STOP_DECELS_MPS2), 30, 4)
    np.testing.assert_array_equal(follow[1:], stops)  # the stops as before, after it
    assert follow[0, -1, 0] - 40.0 > 20.0 and follow[0, -1, 3] > 7.0  # keeps its speed
    assert np.abs(follow[0, :, 1] + 1.6).max() < 0.05
    slow = make_scene(straight_roadmap(), ego=(40.0, -1.6, 0.0, 8.0), agents=[("car", "car", 55.0, -1.6, 0.0, 3.0)])
    behind = stop_candidates(slow, 30, follow=True)[0]
    car = np.stack([55.0 + 3.0 * 0.1 * np.arange(1, 31), np.full(30, -1.6), np.zeros(30),
                    np.full(30, EGO_SIZE[0]), np.full(30, EGO_SIZE[1])], axis=1)
    boxes = np.concatenate([behind[:, :3], np.tile(EGO_SIZE, (30, 1))], axis=1)
    assert not boxes_overlap(boxes, car).any() and behind[-1, 3] < 6.0
