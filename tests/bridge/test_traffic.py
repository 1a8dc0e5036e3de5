"""Routes for SUMO's drivers on the tiny intersection: junction lanes, the road past the log, and
where a vehicle stands with respect to its route."""

import numpy as np
import pytest

from bridge.traffic import nearest_edges, placement, route_from_lanes
from sumo_scenarios.roadmap import load_roadmap

pytestmark = pytest.mark.sumo  # the net is built with netconvert


@pytest.fixture(scope="module")
def roadmap(tiny_net):
    return load_roadmap(tiny_net)


def test_a_track_that_starts_in_the_junction_gets_the_edge_before_it(roadmap):
    straight = next(s for s in roadmap.lanes["W2C_0"].successors if "C2E_0" in roadmap.lanes[s].successors)
    route = route_from_lanes(roadmap, (straight, "C2E_0"))
    assert route.edges == ("W2C", "C2E")
    assert straight in route.junction_lanes


def test_a_route_goes_on_straight_past_the_log_to_where_the_net_ends(roadmap):
    route = route_from_lanes(roadmap, ("W2C_0",))
    assert route.edges == ("W2C", "C2E")  # straight on through the junction, not a turn
    assert route.ends_net  # the arm ends at node E


def test_placement_on_an_edge_in_the_junction_and_off_the_route(roadmap, eastbound_lane_y, southbound_lane_x):
    route = route_from_lanes(roadmap, ("W2C_0",))
    east = 0.0
    assert placement(route, np.array([-60.0, eastbound_lane_y, east, 8.0]), 4.5) == "edge"
    assert placement(route, np.array([-2.25, eastbound_lane_y, east, 8.0]), 4.5) == "junction"
    assert placement(route, np.array([southbound_lane_x, 60.0, -np.pi / 2, 8.0]), 4.5) == "off"


def test_a_ghost_placeholder_edge_is_a_normal_edge_near_it_found_for_many_points_at_once(
        roadmap, eastbound_lane_y, southbound_lane_x):
    points = np.array([[-60.0, eastbound_lane_y], [southbound_lane_x, 60.0], [0.0, 0.0], [-60.0, eastbound_lane_y + 30.0],
                       [5_000.0, 5_000.0]])
    edges = nearest_edges(roadmap, points)
    assert edges[0] == "W2C" and edges[1] in {"N2C", "C2N"}  # the side road: either direction within 5 m
    assert not any(e.startswith(":") for e in edges)  # never a junction's internal edge, even at its centre
    assert edges[3] in {lane.edge_id for lane in roadmap.lanes_near(-60.0, eastbound_lane_y + 30.0, 50.0)}
    assert edges[4] in {lane.edge_id for lane in roadmap.drivable_lanes()}  # far off the net: any edge
    assert nearest_edges(roadmap, np.zeros((0, 2))) == []
    for (x, y), lanes in zip(points, roadmap.lanes_near_points(points, 20.0), strict=True):
        assert lanes == roadmap.lanes_near(x, y, 20.0)
