"""levelX writers: exactly the published columns, the datasets' conventions, and a round trip through
the inD and highD converters that keeps every position within a centimetre."""

import numpy as np
import pandas as pd
import pytest
import shapely

from sumo_scenarios.errors import DataError
from sumo_scenarios.levelx_write import (
    HIGHD_RECORDING_META_COLUMNS,
    HIGHD_TRACKS_COLUMNS,
    HIGHD_TRACKS_META_COLUMNS,
    IND_RECORDING_META_COLUMNS,
    IND_TRACKS_COLUMNS,
    IND_TRACKS_META_COLUMNS,
    HighDRecordingInfo,
    IndRecordingInfo,
    write_highd,
    write_ind,
)

DT = 0.04
IND_INFO = IndRecordingInfo(recording_id=107, location_id=1, speed_limit_mps=13.889, lat_lon=(50.78, 6.07),
                            utm_origin_xy=(293487.12, 5629711.59), ortho_px_to_meter=0.0081464)
UPPER = (8.0, 11.75, 15.5, 19.25)
LOWER = (21.75, 25.5, 29.25, 33.0)
HIGHD_INFO = HighDRecordingInfo(recording_id=3, location_id=0, speed_limit_mps=33.333, upper_lane_markings_m=UPPER,
                                lower_lane_markings_m=LOWER, section_x_m=(0.0, 400.0))
LANE_Y_IMAGE = {3: 13.625, 6: 23.625, 7: 27.375, 8: 31.125}
"""Image y of the lane centres used below: highD lane ids between the markings."""


def track(agent_id, kind, frames, x0, y0, heading_rad, speed_mps, length, width):
    """A straight track at constant speed, one row per frame of 0.04 s."""
    f = np.asarray(frames)
    t = f * DT
    return pd.DataFrame({
        "frame": f, "t": np.round(t, 6), "agent_id": agent_id, "kind": kind,
        "x": x0 + speed_mps * np.cos(heading_rad) * (t - t[0]), "y": y0 + speed_mps * np.sin(heading_rad) * (t - t[0]),
        "heading": heading_rad, "speed": speed_mps, "length": length, "width": width,
    })


@pytest.fixture
def ind_log():
    return pd.concat([
        track("car-a", "car", range(0, 50), 10.0, -20.0, 0.0, 10.0, 4.5, 1.8),
        track("truck-b", "truck", range(10, 50), 30.0, -40.0, np.pi / 2, 6.0, 8.5, 2.4),
        track("bus-c", "bus", range(0, 31), 60.0, -30.0, np.radians(200.0), 5.0, 12.0, 2.5),
        track("bike-d", "bicycle", range(5, 41), 20.0, -10.0, -np.pi / 4, 4.0, 1.8, 0.6),
        track("ped-e", "pedestrian", range(0, 50), 40.0, -5.0, np.pi, 1.3, 0.5, 0.5),
    ], ignore_index=True)


def header(path):
    return tuple(path.read_text().splitlines()[0].split(","))


def test_ind_files_have_the_published_columns_and_conventions(ind_log, tmp_path):
    written = write_ind(ind_log, tmp_path / "107", IND_INFO)
    files = written.files
    assert header(files.recording_meta) == IND_RECORDING_META_COLUMNS
    assert header(files.tracks_meta) == IND_TRACKS_META_COLUMNS
    assert header(files.tracks) == IND_TRACKS_COLUMNS
    assert '"' not in files.tracks_meta.read_text()  # no quoting, as the datasets write it
    # Track ids in order of first appearance, ties by agent id: bus-c, car-a, ped-e (frame 0), bike-d, truck-b.
    assert dict(written.track_ids) == {"bus-c": 0, "car-a": 1, "ped-e": 2, "bike-d": 3, "truck-b": 4}
    meta = pd.read_csv(files.recording_meta, keep_default_na=False).iloc[0]
    assert (meta.frameRate, meta.numTracks, meta.numVehicles, meta.numVRUs) == (25, 5, 3, 2)
    assert meta.duration == pytest.approx(50 * DT) and meta.latLocation == pytest.approx(50.78)
    tm = pd.read_csv(files.tracks_meta).set_index("trackId")
    assert list(tm["class"]) == ["truck_bus", "car", "pedestrian", "bicycle", "truck_bus"]
    assert (tm.loc[[2, 3], ["width", "length"]] == 0).all().all()  # inD gives VRUs no size
    assert tuple(tm.loc[4, ["initialFrame", "finalFrame", "numFrames", "width", "length"]]) == (10, 49, 40, 2.4, 8.5)
    tr = pd.read_csv(files.tracks)
    bus = tr[tr.trackId == 0]
    assert bus.heading.iloc[0] == pytest.approx(200.0)
    assert (tr.heading >= 0).all() and (tr.heading < 360).all()
    assert bus.xVelocity.iloc[0] == pytest.approx(5.0 * np.cos(np.radians(200.0)), abs=1e-3)
    assert np.allclose(tr.lonVelocity, np.hypot(tr.xVelocity, tr.yVelocity), atol=2e-3)
    assert np.allclose(tr.latVelocity, 0.0, atol=1e-3) and np.allclose(tr.xAcceleration, 0.0, atol=1e-3)
    truck = tr[tr.trackId == 4]
    assert list(truck.trackLifetime) == list(range(40)) and truck.frame.iloc[0] == 10


def test_ind_writer_refuses_a_kind_ind_has_no_class_for_and_writes_nothing(ind_log, tmp_path):
    moto = track("moto", "motorcycle", range(0, 10), 0.0, 0.0, 0.0, 8.0, 2.2, 0.9)
    with pytest.raises(DataError, match="motorcycle"):
        write_ind(pd.concat([ind_log, moto]), tmp_path / "out" / "107", IND_INFO)
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_ind_writer_refuses_text_that_would_break_the_csv(ind_log, tmp_path):
    info = IndRecordingInfo(**{**IND_INFO.__dict__, "weekday": "Monday, early"})
    with pytest.raises(DataError, match="weekday"):
        write_ind(ind_log, tmp_path / "107", info)


@pytest.mark.sumo
def test_ind_round_trip_through_the_converter_keeps_positions(ind_log, tmp_path, tiny_net):
    from sumo_scenarios.convert.ind import convert_ind

    written = write_ind(ind_log, tmp_path / "csv" / "107", IND_INFO)
    rec = convert_ind(written.files.tracks, tiny_net, tmp_path / "rt", traffic="generated", split="test").recording
    back = rec.log
    assert rec.meta.traffic == "generated" and set(back.agent_id) == {str(i) for i in written.track_ids.values()}
    for agent, tid in written.track_ids.items():
        src = ind_log[ind_log.agent_id == agent]
        got = back[back.agent_id == str(tid)]
        # The converter resamples 25 Hz to 10 Hz (time 0 is the first frame in both): compare at its times.
        x = np.interp(got.t, src.t, src.x)
        y = np.interp(got.t, src.t, src.y)
        assert np.abs(got.x - x).max() < 0.01 and np.abs(got.y - y).max() < 0.01, agent
        assert np.allclose(np.cos(got.heading - src.heading.iloc[0]), 1.0, atol=1e-6), agent
    sizes = back.groupby("agent_id")[["length", "width"]].first()
    assert tuple(sizes.loc[str(written.track_ids["truck-b"])]) == (8.5, 2.4)


@pytest.fixture
def highd_log():
    east, west = 0.0, np.pi
    frames = range(0, 25)
    return pd.concat([
        track("a", "car", frames, 100.0, -LANE_Y_IMAGE[7], east, 20.0, 4.5, 1.8),
        track("b", "car", frames, 130.0, -LANE_Y_IMAGE[7], east, 20.0, 4.5, 1.8),
        track("c", "car", frames, 101.0, -LANE_Y_IMAGE[6], east, 20.0, 4.5, 1.8),
        track("d", "car", frames, 80.0, -LANE_Y_IMAGE[8], east, 20.0, 4.5, 1.8),
        track("t", "truck", frames, 120.0, -LANE_Y_IMAGE[6], east, 20.0, 12.0, 2.5),
        track("u", "bus", frames, 200.0, -LANE_Y_IMAGE[3], west, 25.0, 12.0, 2.5),
    ], ignore_index=True)


def test_highd_files_have_the_published_columns_and_conventions(highd_log, tmp_path):
    written = write_highd(highd_log, tmp_path / "03", HIGHD_INFO)
    files = written.files
    assert header(files.recording_meta) == HIGHD_RECORDING_META_COLUMNS
    assert header(files.tracks_meta) == HIGHD_TRACKS_META_COLUMNS
    assert header(files.tracks) == HIGHD_TRACKS_COLUMNS
    ids = dict(written.track_ids)
    assert ids == {"a": 1, "b": 2, "c": 3, "d": 4, "t": 5, "u": 6}
    meta = pd.read_csv(files.recording_meta, keep_default_na=False).iloc[0]
    assert meta.upperLaneMarkings == "8;11.75;15.5;19.25" and meta.lowerLaneMarkings == "21.75;25.5;29.25;33"
    assert (meta.numVehicles, meta.numCars, meta.numTrucks) == (6, 4, 2)
    tm = pd.read_csv(files.tracks_meta).set_index("id")
    assert list(tm["class"]) == ["Car", "Car", "Car", "Car", "Truck", "Truck"]
    assert list(tm.drivingDirection) == [2, 2, 2, 2, 2, 1]
    assert tuple(tm.loc[5, ["width", "height"]]) == (12.0, 2.5)  # width is the length along x
    assert tm.loc[1, "minDHW"] == pytest.approx(25.5) and tm.loc[2, "minDHW"] == -1  # b has nobody ahead
    assert tm.loc[6, "meanXVelocity"] == pytest.approx(25.0) and tm.loc[1, "initialFrame"] == 1  # frames from 1
    tr = pd.read_csv(files.tracks)
    first = tr[tr.frame == 1].set_index("id")
    a = first.loc[1]
    assert (a.x, a.y, a.width, a.height) == pytest.approx((97.75, 27.375 - 0.9, 4.5, 1.8))  # top-left corner
    assert (a.xVelocity, a.yVelocity) == pytest.approx((20.0, 0.0))
    assert (a.laneId, first.loc[3].laneId, first.loc[4].laneId, first.loc[6].laneId) == (7, 6, 8, 3)
    # a: b ahead 25.5 m (front to rear), c beside it on the left, the truck further ahead on the left
    # (it does not overlap a along x), d behind on the right.
    expected_a = {"precedingId": 2, "followingId": 0, "leftPrecedingId": 5, "leftAlongsideId": 3, "leftFollowingId": 0,
                  "rightPrecedingId": 0, "rightAlongsideId": 0, "rightFollowingId": 4}
    assert {k: int(a[k]) for k in expected_a} == expected_a
    assert (a.dhw, a.thw, a.ttc, a.precedingXVelocity) == pytest.approx((25.5, 25.5 / 20.0, 0.0, 20.0))
    b = first.loc[2]
    assert (b.followingId, b.leftFollowingId, b.leftPrecedingId, b.precedingId) == (1, 5, 0, 0)
    u = first.loc[6]  # the upper carriageway drives towards -x: its front sight ends at x = 0
    assert (u.xVelocity, u.frontSightDistance, u.backSightDistance) == pytest.approx((-25.0, 200.0, 200.0))
    assert (a.frontSightDistance, a.backSightDistance) == pytest.approx((300.0, 100.0))


def test_highd_neighbours_follow_the_vehicles_over_time(tmp_path):
    # A car overtakes a slower one in the lane to its left: behind it, then beside it, then ahead.
    fast = track("fast", "car", range(0, 100), 50.0, -LANE_Y_IMAGE[6], 0.0, 30.0, 4.5, 1.8)
    slow = track("slow", "car", range(0, 100), 70.0, -LANE_Y_IMAGE[7], 0.0, 20.0, 4.5, 1.8)
    tr = pd.read_csv(write_highd(pd.concat([fast, slow]), tmp_path / "01", HIGHD_INFO).files.tracks)
    s = tr[tr.id == 2].set_index("frame")  # "slow" appears with "fast" in frame 1 and sorts after it
    gap_x = (70.0 + 20.0 * DT * (s.index - 1)) - (50.0 + 30.0 * DT * (s.index - 1))  # slow minus fast
    assert (s.leftFollowingId[gap_x > 4.5] == 1).all() and (s.leftAlongsideId[np.abs(gap_x) < 4.5] == 1).all()
    assert (s.leftPrecedingId[gap_x < -4.5] == 1).all() and (s.leftPrecedingId[gap_x > 0] == 0).all()


def test_highd_writer_refuses_road_users_highd_does_not_have(highd_log, tmp_path):
    bike = track("bike", "bicycle", range(0, 5), 10.0, -LANE_Y_IMAGE[8], 0.0, 5.0, 1.8, 0.6)
    with pytest.raises(DataError, match="bicycle"):
        write_highd(pd.concat([highd_log, bike]), tmp_path / "out" / "03", HIGHD_INFO)
    assert not (tmp_path / "out").exists()
    with pytest.raises(DataError, match="lower_lane_markings_m"):
        HighDRecordingInfo(recording_id=1, location_id=0, speed_limit_mps=-1, upper_lane_markings_m=UPPER,
                           lower_lane_markings_m=(10.0, 12.0), section_x_m=(0.0, 400.0))


@pytest.mark.sumo
def test_highd_round_trip_through_the_converter_keeps_positions(highd_log, tmp_path):
    from sumo_scenarios.convert.highd import convert_highd

    written = write_highd(highd_log, tmp_path / "csv" / "03", HIGHD_INFO)
    rec = convert_highd(written.files.tracks, tmp_path / "rt", traffic="generated", split="train").recording
    back = rec.log
    for agent, tid in written.track_ids.items():
        src = highd_log[highd_log.agent_id == agent]
        got = back[back.agent_id == str(tid)]
        x = np.interp(got.t, src.t, src.x)
        y = np.interp(got.t, src.t, src.y)
        assert np.abs(got.x - x).max() < 0.01 and np.abs(got.y - y).max() < 0.01, agent
        assert np.allclose(np.cos(got.heading - src.heading.iloc[0]), 1.0, atol=1e-6), agent
        assert (got.length.iloc[0], got.width.iloc[0]) == (src.length.iloc[0], src.width.iloc[0])
    inside = shapely.contains_xy(rec.roadmap.drivable_area, back["x"].to_numpy(), back["y"].to_numpy())
    assert inside.all()  # the rebuilt road holds every vehicle
