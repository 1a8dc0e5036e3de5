import numpy as np
import pandas as pd
import pytest

from sumo_scenarios.convert.highd import convert_highd, parse_markings
from sumo_scenarios.errors import DataError
from tests.sumo_scenarios.convert.files import HIGHD_LOWER_M, HIGHD_UPPER_M, write_highd


@pytest.fixture(scope="module")
def converted(tmp_path_factory):
    prefix = write_highd(tmp_path_factory.mktemp("highd"))
    return prefix, convert_highd(prefix, tmp_path_factory.mktemp("out") / "highd_01")


@pytest.mark.sumo
def test_converted_lanes_contain_the_converted_vehicles(converted):
    _, result = converted
    share = result.report.quality.inside_share
    print(f"highD vehicle positions inside the drivable area: {share:.2%}")
    assert share >= 0.99
    assert result.recording.meta.family == "trafficjams" and result.recording.meta.source == "highD"


@pytest.mark.sumo
def test_boxes_become_centres_in_a_y_up_frame_with_headings_from_the_direction(converted):
    prefix, result = converted
    raw = pd.read_csv(f"{prefix}_tracks.csv")
    log = result.recording.log.set_index(["agent_id", "frame"])
    first = raw[(raw["id"] == 1) & (raw["frame"] == 1)].iloc[0]  # upper lane 0, driving towards -x
    row = log.loc[("1", 0)]
    assert row["x"] == pytest.approx(first["x"] + first["width"] / 2)
    assert row["y"] == pytest.approx(-(first["y"] + first["height"] / 2))
    assert (row["length"], row["width"]) == (first["width"], first["height"])
    assert abs(abs(row["heading"]) - np.pi) < 0.02  # westward, slightly off by the lane drift
    assert row["heading"] == pytest.approx(np.arctan2(-first["yVelocity"], first["xVelocity"]))
    lower = log.loc[("7", 0)]
    assert abs(lower["heading"]) < 0.02
    truck = result.recording.log.query("agent_id == '11'")
    assert set(truck["kind"]) == {"truck"} and set(truck["length"]) == {12.0}


@pytest.mark.sumo
def test_lane_widths_and_order_follow_the_markings(converted):
    _, result = converted
    lanes = result.recording.roadmap.lanes
    # Lane 0 is the rightmost in the driving direction: the upper (westbound) carriageway's top lane,
    # the lower (eastbound) carriageway's bottom lane; y up = minus the image y.
    assert lanes["upper_0"].shape[0, 1] == pytest.approx(-(HIGHD_UPPER_M[0] + HIGHD_UPPER_M[1]) / 2, abs=0.01)
    assert lanes["lower_0"].shape[0, 1] == pytest.approx(-(HIGHD_LOWER_M[-2] + HIGHD_LOWER_M[-1]) / 2, abs=0.01)
    assert lanes["upper_0"].width_m == pytest.approx(HIGHD_UPPER_M[1] - HIGHD_UPPER_M[0], abs=0.01)
    assert lanes["upper_0"].shape[0, 0] > lanes["upper_0"].shape[-1, 0]  # towards -x


@pytest.mark.parametrize("text", ["", "8.5", "8.5;x", "12.0;8.5", "8.5;nan"])
def test_bad_lane_markings(tmp_path, text):
    with pytest.raises(DataError, match="upperLaneMarkings"):
        parse_markings(text, tmp_path / "01_recordingMeta.csv", "upperLaneMarkings")


@pytest.mark.parametrize("column, value, words", [
    ("drivingDirection", "3", ["drivingDirection", "on line 2"]),
    ("class", "Bus?", ["class", "'Bus?' on line 2"]),
    ("height", "0", ["height", "positive"]),
])
def test_malformed_tracks_meta(tmp_path, column, value, words):
    prefix = write_highd(tmp_path / "data", seconds=2.0)
    path = f"{prefix}_tracksMeta.csv"
    df = pd.read_csv(path, dtype=str)
    df.loc[0, column] = value
    df.to_csv(path, index=False)
    with pytest.raises(DataError) as err:
        convert_highd(prefix, tmp_path / "out" / "highd_01")
    assert all(w in str(err.value) for w in words), str(err.value)
    assert "01_tracksMeta.csv" in str(err.value)
    assert not (tmp_path / "out").exists()


@pytest.mark.sumo
def test_the_caller_sets_the_source_and_how_scenarios_are_cut(converted, tmp_path):
    from sumo_scenarios.extract import ExtractConfig

    prefix, default = converted
    short = ExtractConfig(episode_s=4.0, stride_s=4.0, max_per_agent=2)
    result = convert_highd(prefix, tmp_path / "gen_01", traffic="generated", source="generated, highD format",
                           extract_config=short)
    meta = result.recording.meta
    assert (meta.source, meta.traffic) == ("generated, highD format", "generated")
    durations = {round(sc.end_s - sc.start_s, 6) for sc in result.recording.scenarios}
    assert durations == {4.0} and {round(sc.end_s - sc.start_s, 6) for sc in default.recording.scenarios} == {8.0}
    # 12 s tracks hold one 8 s window each, but two 4 s ones.
    assert len(result.recording.scenarios) > len(default.recording.scenarios)
