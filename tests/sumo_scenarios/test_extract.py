"""Scenario extraction on hand-written logs over a straight two-way road (A at x=0, B at x=200)."""

import numpy as np
import pandas as pd
import pytest

from sumo_scenarios.errors import DataError
from sumo_scenarios.extract import (
    ExtractConfig,
    extract_scenarios,
    overlapping_pairs,
    split_for_recording,
)
from sumo_scenarios.netbuild import build_plain_net
from sumo_scenarios.recording import SPLITS
from sumo_scenarios.roadmap import load_roadmap

EAST_Y = -1.6  # centre of lane AB_0 (right-hand traffic, 3.2 m lanes)
WEST_Y = 1.6  # centre of lane BA_0
DT = 0.1


@pytest.fixture(scope="module")
def road(tmp_path_factory):
    nodes = [{"id": "A", "x": 0, "y": 0}, {"id": "B", "x": 200, "y": 0}]
    edges = [{"id": "AB", "from": "A", "to": "B", "speed": 13.89},
             {"id": "BA", "from": "B", "to": "A", "speed": 13.89}]
    net = build_plain_net(nodes, edges, tmp_path_factory.mktemp("road") / "road.net.xml")
    return load_roadmap(net)


def track(agent, x0, speed, first, last, *, y=EAST_Y, heading=0.0, kind="car", size=(4.0, 1.8)):
    """Rows of an agent moving along its heading at constant speed from frame ``first`` to ``last``."""
    f = np.arange(first, last + 1)
    x = x0 + np.cos(heading) * speed * (f - first) * DT
    return pd.DataFrame({"frame": f, "t": f * DT, "agent_id": agent, "kind": kind, "x": x, "y": y,
                         "heading": heading, "speed": speed, "length": size[0], "width": size[1]})


def log_of(*tracks):
    return pd.concat(tracks, ignore_index=True)


def egos(scenarios):
    return sorted({s.ego_id for s in scenarios})


@pytest.mark.sumo  # the road is built with netconvert
def test_a_parked_car_or_a_cyclist_is_never_an_ego(road):
    log = log_of(track("mover", 10, 8.0, 0, 150),
                 track("parked", 60, 0.0, 0, 150, y=WEST_Y, heading=np.pi),
                 track("cyclist", 20, 5.0, 0, 150, y=WEST_Y, kind="bicycle", size=(1.6, 0.65)))
    scenarios = extract_scenarios(log, road, "rec", "train")
    assert egos(scenarios) == ["mover"]


@pytest.mark.sumo  # the road is built with netconvert
def test_a_car_overlapping_another_at_start_is_rejected(road):
    base = [track("a", 10, 8.0, 0, 100), track("b", 40, 0.0, 0, 100, y=WEST_Y, heading=np.pi)]
    assert [s.id for s in extract_scenarios(log_of(*base), road, "rec", "train")] == ["rec/a@1.0"]
    # "ghost" sits on a's box around its start frame (10) only, too briefly to be an ego itself.
    ghost = track("ghost", 10 + 8.0 * 1.0 + 1.0, 0.0, 5, 15)
    assert extract_scenarios(log_of(*base, ghost), road, "rec", "train") == []


@pytest.mark.sumo  # the road is built with netconvert
def test_a_car_alone_on_the_map_is_rejected(road):
    assert extract_scenarios(log_of(track("a", 10, 8.0, 0, 100)), road, "rec", "train") == []
    far = track("far", 190, 0.0, 0, 100, y=WEST_Y, heading=np.pi)  # 92 m from a's end: never within 30 m
    assert extract_scenarios(log_of(track("a", 10, 8.0, 0, 100), far), road, "rec", "train") == []
    near = track("near", 70, 0.0, 0, 100, y=WEST_Y, heading=np.pi)  # a passes it at t=7.5 s
    assert egos(extract_scenarios(log_of(track("a", 10, 8.0, 0, 100), near), road, "rec", "train")) == ["a"]


@pytest.mark.sumo  # the road is built with netconvert
def test_a_long_track_gives_scenarios_at_the_stride_up_to_the_limit(road):
    # 4 m/s for 45 s: 180 m, a follower 10 m behind. Windows of 1 s history + 8 s episode start at
    # 1, 9, 17, 25, 33 s (the next would end at 49 s, after the track).
    log = log_of(track("slow", 10, 4.0, 0, 450), track("follower", 0, 4.0, 0, 450))
    starts = [s.start_s for s in extract_scenarios(log, road, "rec", "train", ExtractConfig(max_per_agent=10))
              if s.ego_id == "slow"]
    assert starts == pytest.approx([1.0, 9.0, 17.0, 25.0, 33.0])
    limited = [s for s in extract_scenarios(log, road, "rec", "train") if s.ego_id == "slow"]
    assert [s.start_s for s in limited] == pytest.approx([1.0, 9.0, 17.0])  # max_per_agent=3 by default
    dense = ExtractConfig(stride_s=4.0, max_per_agent=20)
    halves = [s.start_s for s in extract_scenarios(log, road, "rec", "train", dense) if s.ego_id == "slow"]
    assert halves == pytest.approx([1.0 + 4.0 * i for i in range(10)])  # the last ends at 45 s


@pytest.mark.sumo  # the road is built with netconvert
def test_windows_lie_inside_the_track_and_end_at_the_goal(road):
    a = track("a", 10, 6.0, 30, 200)
    log = log_of(a, track("b", 100, 0.0, 0, 250, y=WEST_Y, heading=np.pi))
    scenarios = extract_scenarios(log, road, "rec", "val", ExtractConfig(stride_s=3.0))
    assert scenarios, "a moves 48 m per episode next to b"
    for s in scenarios:
        assert s.start_s - s.history_s >= 3.0 - 1e-9 and s.end_s <= 20.0 + 1e-9
        assert s.duration_s == pytest.approx(8.0) and s.split == "val"
        end = a[np.isclose(a.t, s.end_s)].iloc[0]
        assert s.goal_xy == pytest.approx((end.x, end.y)) and s.goal_heading_rad == pytest.approx(0.0)
        assert s.route_lanes == ("AB_0",)
        assert s.id == f"rec/a@{s.start_s:.1f}"


@pytest.mark.sumo  # the road is built with netconvert
def test_no_window_spans_a_gap_in_the_track(road):
    # a is missing for frames 60..64: windows (90 frames each) fit only after the gap.
    a = track("a", 10, 6.0, 0, 250)
    a = a[(a.frame < 60) | (a.frame > 64)]
    log = log_of(a, track("b", 100, 0.0, 0, 250, y=WEST_Y, heading=np.pi))
    scenarios = extract_scenarios(log, road, "rec", "train", ExtractConfig(stride_s=1.0, max_per_agent=50))
    assert scenarios and all(s.start_s - s.history_s >= 6.5 - 1e-9 for s in scenarios)
    assert min(s.start_s for s in scenarios) == pytest.approx(7.5)


@pytest.mark.sumo  # the road is built with netconvert
def test_a_path_off_the_map_has_no_route_and_no_scenario(road):
    off = track("off", 10, 8.0, 0, 100, y=40.0)  # 40 m north of the road
    assert extract_scenarios(log_of(off, track("b", 50, 0.0, 0, 100, y=38.0)), road, "rec", "train") == []


@pytest.mark.sumo  # the road is built with netconvert
def test_extraction_is_deterministic(road):
    log = log_of(track("a", 10, 6.0, 0, 300), track("b", 0, 6.0, 0, 300),
                 track("c", 100, 0.0, 0, 300, y=WEST_Y, heading=np.pi))
    first = extract_scenarios(log, road, "rec", "train")
    assert first == extract_scenarios(log.sample(frac=1.0, random_state=1), road, "rec", "train")
    assert [(s.start_s, s.ego_id) for s in first] == sorted((s.start_s, s.ego_id) for s in first)


def test_config_checks_itself():
    with pytest.raises(DataError, match="episode_s"):
        ExtractConfig(episode_s=2.0, horizon_s=3.0)
    with pytest.raises(DataError, match="max_per_agent"):
        ExtractConfig(max_per_agent=0)


def test_split_is_stable_and_follows_the_fractions():
    ids = [f"rec-{i}" for i in range(2000)]
    splits = [split_for_recording(i) for i in ids]
    assert splits == [split_for_recording(i) for i in ids]
    share = {s: splits.count(s) / len(ids) for s in SPLITS}
    assert share["train"] == pytest.approx(0.7, abs=0.04) and share["test"] == pytest.approx(0.15, abs=0.03)
    assert {split_for_recording(i, (0.0, 0.0, 1.0)) for i in ids[:50]} == {"test"}
    assert splits != [split_for_recording(i, seed=1) for i in ids]
    with pytest.raises(DataError):
        split_for_recording("x", (0.5, 0.5, 0.5))


def test_overlapping_pairs_finds_exactly_the_touching_frames():
    a = track("a", 0, 10.0, 0, 20)  # x = 0 .. 20 m
    b = track("b", 30, -10.0, 0, 20, heading=0.0).assign(x=lambda d: 30.0 - (d.frame * 1.0))  # 30 .. 10 m
    # Centres meet when 30 - f = f; 4 m long boxes touch while |30 - 2f| <= 4: frames 13..17.
    pairs = overlapping_pairs(log_of(a, b))
    assert pairs["frame"].tolist() == [13, 14, 15, 16, 17]
    assert set(zip(pairs.agent_a, pairs.agent_b, strict=True)) == {("a", "b")}
    assert overlapping_pairs(log_of(a, b.assign(y=EAST_Y + 5.0))).empty


@pytest.mark.sumo  # the road is built with netconvert
def test_the_route_goes_on_past_the_end_of_the_episode(tmp_path):
    nodes = [{"id": "A", "x": 0, "y": 0}, {"id": "M", "x": 100, "y": 0}, {"id": "B", "x": 200, "y": 0}]
    edges = [{"id": "AM", "from": "A", "to": "M"}, {"id": "MB", "from": "M", "to": "B"}]
    roadmap = load_roadmap(build_plain_net(nodes, edges, tmp_path / "two.net.xml"))
    # The episode (1 s to 9 s) ends at x = 82 m on AM; the track goes on to x = 170 m on MB.
    log = log_of(track("ego", 10, 8.0, 0, 200), track("other", 30, 8.0, 0, 200))
    def first_route(beyond_s):
        config = ExtractConfig(max_per_agent=1, route_beyond_s=beyond_s)
        return next(s for s in extract_scenarios(log, roadmap, "rec", "train", config) if s.ego_id == "ego").route_lanes
    assert first_route(0.0) == ("AM_0",)
    assert first_route(10.0)[0] == "AM_0" and first_route(10.0)[-1] == "MB_0"
