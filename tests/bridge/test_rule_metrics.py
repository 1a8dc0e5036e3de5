"""Speed limit, driving direction and red lights on the code-built intersection (13.9 m/s lanes,
eastbound lanes at y = -1.6 and -4.8 on the west arm, westbound ones at y = +1.6 and +4.8)."""

import numpy as np
import pytest

from bridge.rule_metrics import (
    driving_direction_compliance,
    lanes_under,
    red_light_crossings,
    speed_limit_compliance,
)
from sumo_scenarios.handmade import SPEED_LIMIT_MPS, intersection_roadmap

DT = 0.1


def east(speed_mps: float, y_m: float, steps: int = 40, x0_m: float = -140.0) -> np.ndarray:
    x = x0_m + speed_mps * DT * np.arange(steps)
    return np.column_stack([x, np.full(steps, y_m), np.zeros(steps), np.full(steps, speed_mps)])


@pytest.fixture(scope="module")
def roadmap():
    return intersection_roadmap()


def test_the_lane_under_a_car_is_the_one_it_drives_along(roadmap):
    lanes = roadmap.drivable_lanes()
    idx, cos, junction = lanes_under(roadmap, np.array([[-100.0, -1.6], [-100.0, 1.6], [-100.0, 40.0]]), np.zeros(3))
    assert not junction.any()
    assert lanes[idx[0]].id == "Win_0" and cos[0] == pytest.approx(1.0)
    assert lanes[idx[1]].id == "Wout_0" and cos[1] == pytest.approx(-1.0)  # only a lane the other way
    assert idx[2] == -1 and np.isnan(cos[2])  # off the road


def test_within_the_limit_is_not_speeding_beyond_it_is(roadmap):
    assert speed_limit_compliance(east(SPEED_LIMIT_MPS, -1.6), DT, roadmap) == {
        "speeding": False, "overspeed_max_mps": pytest.approx(0.0, abs=1e-9)}
    m = speed_limit_compliance(east(SPEED_LIMIT_MPS + 3.0, -1.6), DT, roadmap)
    assert m["speeding"] and m["overspeed_max_mps"] == pytest.approx(3.0)
    assert not speed_limit_compliance(east(SPEED_LIMIT_MPS + 0.4, -1.6), DT, roadmap)["speeding"]  # tolerance
    assert not speed_limit_compliance(east(30.0, 40.0), DT, roadmap)["speeding"]  # no lane, no limit


def test_driving_against_the_lane_is_wrong_way(roadmap):
    right = driving_direction_compliance(east(10.0, -1.6), DT, roadmap)
    assert right == {"wrong_way": False, "wrong_way_max_m": 0.0}
    wrong = driving_direction_compliance(east(10.0, 1.6), DT, roadmap)  # eastbound on a westbound lane
    assert wrong["wrong_way"] and wrong["wrong_way_max_m"] == pytest.approx(10.0)  # 1 s at 10 m/s
    slow = driving_direction_compliance(east(1.5, 1.6), DT, roadmap)  # 1.5 m in any second: under 2 m
    assert not slow["wrong_way"] and slow["wrong_way_max_m"] == pytest.approx(1.5)


def test_crossing_a_stop_line_on_red_counts_once_at_the_step_it_is_crossed():
    front = np.array([0.0, 4.0, 8.0, 12.0, 16.0])
    stops = np.array([10.0, 30.0])
    red = np.ones((5, 2), dtype=bool)
    assert red_light_crossings(front, stops, red) == [(3, 0)]
    red[2, 0] = False  # green when it drove over the line (red again once past it)
    assert red_light_crossings(front, stops, red) == []
    assert red_light_crossings(np.full(5, 9.0), stops, np.ones((5, 2), dtype=bool)) == []  # stopped before it


def test_the_route_lane_is_preferred_where_lanes_overlap_and_junctions_are_not_judged_for_direction(roadmap):
    lanes = roadmap.drivable_lanes()
    at_entry = np.array([[-9.0, -1.6]])  # where the straight and the turning junction lanes begin
    idx, _, junction = lanes_under(roadmap, at_entry, np.zeros(1), prefer=(":J_WS0",))
    assert lanes[idx[0]].id == ":J_WS0" and junction[0]
    # Driving west through the junction square, across the eastbound movements: not the wrong way.
    across = np.column_stack([np.linspace(9.0, -9.0, 19), np.full(19, -1.6), np.full(19, np.pi), np.full(19, 10.0)])
    assert not driving_direction_compliance(across, DT, roadmap)["wrong_way"]
