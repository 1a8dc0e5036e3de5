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
