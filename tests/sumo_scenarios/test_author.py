"""Authoring a recording from a net and demand, as a user with a netedit net would."""

import pytest

from sumo_scenarios.author import author_recording
from sumo_scenarios.check import check_recording
from sumo_scenarios.errors import DataError
from sumo_scenarios.tiny import write_tiny_routes

pytestmark = pytest.mark.sumo


def test_routes_become_a_recording_with_scenarios(tmp_path, tiny_net):
    routes = write_tiny_routes(tmp_path / "tiny.rou.xml")
    result = author_recording(tiny_net, tmp_path / "mine", duration_s=40.0, route_files=[routes], split="test")
    rec = result.recording
    assert rec.meta.id == "mine" and rec.meta.traffic == "generated" and rec.meta.split == "test"
    assert len(rec.scenarios) > 0
    assert result.report.quality.inside_share >= 0.99
    assert check_recording(rec.root).ok


def test_random_trips_are_deterministic(tmp_path, tiny_net):
    a = author_recording(tiny_net, tmp_path / "a", duration_s=30.0, random_demand=True, seed=5).recording
    b = author_recording(tiny_net, tmp_path / "b", duration_s=30.0, random_demand=True, seed=5).recording
    assert a.log.equals(b.log)
    assert a.log["agent_id"].nunique() > 3


@pytest.mark.parametrize("demand", [{}, {"route_files": ["x.rou.xml"], "random_demand": True}])
def test_demand_must_be_one_or_the_other(tmp_path, tiny_net, demand):
    with pytest.raises(DataError, match="either route files or random trips"):
        author_recording(tiny_net, tmp_path / "x", duration_s=10.0, **demand)
    assert not (tmp_path / "x").exists()


def test_missing_net_is_named(tmp_path):
    with pytest.raises(DataError, match="nothere.net.xml"):
        author_recording(tmp_path / "nothere.net.xml", tmp_path / "x", duration_s=10.0, random_demand=True)
