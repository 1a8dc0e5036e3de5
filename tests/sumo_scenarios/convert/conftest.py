"""Fixtures of the converter tests: a straight two-way road built with netconvert (``sumo`` tests)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.sumo_scenarios.convert.files import ROAD_LANE_Y_M


@pytest.fixture(scope="session")
def road_net(tmp_path_factory) -> Path:
    """A road along x from -100 m to 400 m: edge E (eastbound, lane centre y = -1.6) and edge W
    (westbound, y = +1.6), one 3.2 m lane each."""
    from sumo_scenarios.netbuild import build_plain_net

    nodes = [{"id": "w", "x": -100.0, "y": 0.0}, {"id": "e", "x": 400.0, "y": 0.0}]
    edges = [{"id": "E", "from": "w", "to": "e", "numLanes": 1, "width": 2 * ROAD_LANE_Y_M, "speed": 15.0},
             {"id": "W", "from": "e", "to": "w", "numLanes": 1, "width": 2 * ROAD_LANE_Y_M, "speed": 15.0}]
    return build_plain_net(nodes, edges, tmp_path_factory.mktemp("road") / "road.net.xml")
