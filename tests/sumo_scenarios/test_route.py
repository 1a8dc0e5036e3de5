"""Map matching and route centre lines on the tiny intersection (W-E main road with two lanes each way)."""

import numpy as np
import pytest

from sumo_scenarios.roadmap import load_roadmap
from sumo_scenarios.route import Polyline, match_lanes, route_centerline

pytestmark = pytest.mark.sumo


@pytest.fixture(scope="module")
def roadmap(tiny_net):
    return load_roadmap(tiny_net)


def lane_y(roadmap, lane_id):
    return float(roadmap.lanes[lane_id].shape[0, 1])


def test_straight_through_the_junction(roadmap):
    y = lane_y(roadmap, "W2C_0")
    x = np.linspace(-100.0, 100.0, 101)
    lanes = match_lanes(roadmap, np.column_stack([x, np.full_like(x, y)]), np.zeros_like(x))
    assert lanes[0] == "W2C_0" and lanes[-1] == "C2E_0"
    assert all(roadmap.lanes[a].successors.count(b) == 1 for a, b in zip(lanes, lanes[1:], strict=False))


def test_right_turn_goes_through_an_internal_lane(roadmap):
    y = lane_y(roadmap, "W2C_0")
    south_x = float(roadmap.lanes["C2S_0"].shape[0, 0])
    approach = np.column_stack([np.linspace(-100.0, -10.0, 46), np.full(46, y)])
    leave = np.column_stack([np.full(46, south_x), np.linspace(-10.0, -100.0, 46)])
    xy = np.concatenate([approach, leave])
    heading = np.concatenate([np.zeros(46), np.full(46, -np.pi / 2)])
    lanes = match_lanes(roadmap, xy, heading)
    assert lanes[0] == "W2C_0" and lanes[-1] == "C2S_0"
    assert any(roadmap.lanes[lane].internal for lane in lanes)


def test_lane_change_is_matched_and_drawn(roadmap):
    y0, y1 = lane_y(roadmap, "W2C_0"), lane_y(roadmap, "W2C_1")
    x = np.linspace(-110.0, -10.0, 51)
    y = np.interp(x, [-70.0, -50.0], [y0, y1])
    lanes = match_lanes(roadmap, np.column_stack([x, y]), np.zeros_like(x))
    assert lanes == ("W2C_0", "W2C_1")
    line = route_centerline(roadmap, lanes)
    assert np.all(np.diff(line.xy[:, 0]) > 0)  # never goes back along the edge
    assert line.xy[0, 1] == pytest.approx(y0) and line.xy[-1, 1] == pytest.approx(y1)


def test_wrong_way_path_does_not_match_the_opposite_lanes(roadmap):
    # Driving west on the eastbound lanes: no lane runs that way there.
    y = lane_y(roadmap, "W2C_0")
    x = np.linspace(-10.0, -100.0, 46)
    lanes = match_lanes(roadmap, np.column_stack([x, np.full_like(x, y)]), np.full_like(x, np.pi))
    assert lanes == ()


def test_polyline_projection_and_interpolation():
    line = Polyline.from_points(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]))
    assert line.length_m == pytest.approx(20.0)
    np.testing.assert_allclose(line.project(np.array([[5.0, 3.0], [12.0, 5.0]])), [5.0, 15.0])
    np.testing.assert_allclose(line.interpolate(np.array([15.0, 25.0])), [[10.0, 5.0], [10.0, 15.0]])
    np.testing.assert_allclose(line.heading(np.array([5.0, 15.0])), [0.0, np.pi / 2])


def test_each_part_of_a_route_has_its_own_lanes_speed_limit(roadmap):
    internal = next(lid for lid in roadmap.lanes["W2C_0"].successors if roadmap.lanes[lid].internal)
    after = roadmap.lanes[internal].successors[0]
    line = route_centerline(roadmap, ("W2C_0", internal, after))
    turn = roadmap.lanes[internal]
    s_turn = line.project(turn.shape[len(turn.shape) // 2])
    s_after = line.project(roadmap.lanes[after].shape[1])
    assert line.speed_limit(s_turn - 0.1) == pytest.approx(turn.speed_limit_mps)
    assert line.speed_limit(s_after - 0.1) == pytest.approx(roadmap.lanes[after].speed_limit_mps)
    assert turn.speed_limit_mps < roadmap.lanes[after].speed_limit_mps
