"""The tiny family: clean, deterministic traffic in every direction, and the scenarios tests rely on."""

import numpy as np
import pandas as pd
import pytest

from sumo_scenarios.extract import overlapping_pairs
from sumo_scenarios.geometry import boxes_offroad
from sumo_scenarios.roadmap import load_roadmap
from sumo_scenarios.tiny import (
    ARMS,
    DURATION_S,
    SCHEDULE,
    STEP_S,
    STRAIGHT_WITH_FOLLOWER,
    build_tiny,
    build_tiny_net,
)

pytestmark = pytest.mark.sumo

MOVES = {a + b for a in "WENS" for b in "WENS" if a != b}


def test_the_log_is_clean(tiny_recording):
    log = tiny_recording.log
    pairs = overlapping_pairs(log)
    assert pairs.empty, f"overlapping boxes:\n{pairs.head()}"
    # The same check finds an overlap as soon as one is there: move one car onto another.
    frame = log[log.agent_id == "v01_WE"].frame.iloc[50]
    a = (log.agent_id == "v01_WE") & (log.frame == frame)
    b = log[(log.agent_id == "v00_WE") & (log.frame == frame)].iloc[0]
    moved = log.copy()
    moved.loc[a, ["x", "y"]] = [b.x - 2.0, b.y]
    assert len(overlapping_pairs(moved)) == 1


def test_every_movement_is_driven_to_its_end(tiny_recording):
    log = tiny_recording.log
    assert {aid.split("_")[1] for aid in log.agent_id.unique()} == MOVES
    assert set(log.kind) == {"car", "truck", "bus"}
    assert log.agent_id.nunique() == len(SCHEDULE)
    last = log.sort_values("frame").groupby("agent_id").last()
    assert (last.t < DURATION_S - 2 * STEP_S).all(), "a vehicle was still on the map (stuck?) at the end"
    for aid, row in last.iterrows():
        exit_xy = np.array(ARMS[aid.split("_")[1][1]])
        assert np.hypot(row.x - exit_xy[0], row.y - exit_xy[1]) < 15.0, aid
        assert abs(np.cos(row.heading) * exit_xy[0] + np.sin(row.heading) * exit_xy[1]) == pytest.approx(120.0, rel=0.01)


def test_sizes_come_from_the_vtypes_and_boxes_stay_on_the_road(tiny_recording):
    log = tiny_recording.log
    sizes = log.groupby("kind")[["length", "width"]].agg(set)
    assert sizes.loc["bus", "length"] == {12.0} and sizes.loc["truck", "width"] == {2.4}
    boxes = log[["x", "y", "heading", "length", "width"]].to_numpy()
    assert not boxes_offroad(tiny_recording.roadmap.drivable_area, boxes).any()


def test_scenarios(tiny_recording):
    rec = tiny_recording
    assert (rec.meta.id, rec.meta.family, rec.meta.split, rec.meta.traffic) == ("tiny-cross", "tiny", "test", "generated")
    assert 5 <= len(rec.scenarios) <= 23  # at most one per vehicle
    rm = rec.roadmap
    for sc in rec.scenarios:
        assert sc.id == f"tiny-cross/{sc.ego_id}@{sc.start_s:.1f}" and sc.split == "test"
        assert any(lane.startswith(":") for lane in sc.route_lanes)  # through the junction
        for a, b in zip(sc.route_lanes, sc.route_lanes[1:], strict=False):
            assert b in rm.lanes[a].successors


def test_a_scenario_drives_straight_through_with_a_vehicle_behind(tiny_recording):
    log = tiny_recording.log
    found = []
    for sc in tiny_recording.scenarios:
        first, last = sc.route_lanes[0].split("_")[0], sc.route_lanes[-1].split("_")[0]
        if first[0] + last[-1] not in ("WE", "EW", "NS", "SN"):
            continue  # not straight through the junction
        now = log[np.isclose(log.t, sc.start_s)]
        ego = now[now.agent_id == sc.ego_id].iloc[0]
        d = now[["x", "y"]].to_numpy() - [ego.x, ego.y]
        along = d @ [np.cos(ego.heading), np.sin(ego.heading)]
        across = d @ [-np.sin(ego.heading), np.cos(ego.heading)]
        behind = (along < -3.0) & (along > -50.0) & (np.abs(across) < 1.0)
        if behind.any():
            found.append(sc.id)
    assert STRAIGHT_WITH_FOLLOWER in found


def test_building_twice_gives_the_same_recording(tiny_recording, tmp_path):
    again = build_tiny(tmp_path)[0]
    pd.testing.assert_frame_equal(again.log, tiny_recording.log)
    assert again.scenarios == tiny_recording.scenarios
    assert again.root == tmp_path / "tiny" / "tiny-cross"


def test_the_net_alone_is_the_recordings_net(tiny_recording, tmp_path):
    net = build_tiny_net(tmp_path)
    rm = load_roadmap(net)
    assert sorted(rm.lanes) == sorted(tiny_recording.roadmap.lanes)
    assert rm.bounds == pytest.approx(tiny_recording.roadmap.bounds)
    assert rm.bounds[0] == pytest.approx(-120.0, abs=1.0) and rm.bounds[3] == pytest.approx(120.0, abs=1.0)
