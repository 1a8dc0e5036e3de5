"""Fixtures of the bridge tests: lanes of the tiny intersection's net (tests/conftest.py builds it)."""

from __future__ import annotations

import pytest

from sumo_scenarios.roadmap import load_roadmap


@pytest.fixture(scope="session")
def eastbound_lane_y(tiny_net) -> float:
    """The y of the centre of the eastbound lane W2C_0 (a straight lane along x)."""
    return float(load_roadmap(tiny_net).lanes["W2C_0"].shape[0, 1])


@pytest.fixture(scope="session")
def southbound_lane_x(tiny_net) -> float:
    """The x of the centre of the single southbound lane N2C_0 of the side road (no room to overtake)."""
    return float(load_roadmap(tiny_net).lanes["N2C_0"].shape[0, 0])
