import numpy as np
import pandas as pd
import pytest

from sumo_scenarios.convert.ngsim import M_PER_FT, convert_ngsim
from sumo_scenarios.errors import DataError
from tests.sumo_scenarios.convert.files import write_ngsim

# The test road's eastbound lane is centred 1.6 m right of x (y = -1.6): 5.25 ft from the left edge.
LANE_X_FT = 1.6 / M_PER_FT
CAR = {"id": 3, "cls": 2, "local_x_ft": LANE_X_FT, "y0_ft": 50.0, "v_ftps": 30.0, "length_ft": 15.0,
       "width_ft": 6.0, "frames": range(100, 220)}
TRUCK = {"id": 8, "cls": 3, "local_x_ft": LANE_X_FT, "y0_ft": 150.0, "v_ftps": 25.0, "length_ft": 40.0,
         "width_ft": 8.5, "frames": range(100, 220)}


@pytest.mark.sumo
def test_front_in_feet_becomes_the_centre_in_metres(tmp_path, road_net):
    csv = write_ngsim(tmp_path / "trajectories.csv", [CAR, TRUCK])
    result = convert_ngsim(csv, road_net, tmp_path / "out" / "us101")
    log = result.recording.log
    car = log[log["agent_id"] == "3"].sort_values("frame")
    t = car["frame"].to_numpy() * 0.1
    front_x = (CAR["y0_ft"] + CAR["v_ftps"] * t) * M_PER_FT
    # Along the road (x), half a length behind the front; to the right of travel is -y.
    assert car["x"].to_numpy() == pytest.approx(front_x - CAR["length_ft"] * M_PER_FT / 2, abs=0.01)
    assert car["y"].to_numpy() == pytest.approx(-1.6, abs=0.01)
    assert np.abs(car["heading"].to_numpy()).max() < 1e-6
    assert car["speed"].to_numpy() == pytest.approx(CAR["v_ftps"] * M_PER_FT)
    assert car["length"].iloc[0] == pytest.approx(15.0 * M_PER_FT)
    assert dict(log.groupby("agent_id")["kind"].first()) == {"3": "car", "8": "truck"}
    assert result.report.quality.inside_share == 1.0
    assert result.recording.meta.source == "NGSIM"


@pytest.mark.sumo
def test_transform_rotates_then_shifts(tmp_path, road_net):
    csv = write_ngsim(tmp_path / "trajectories.csv", [CAR])
    plain = convert_ngsim(csv, road_net, tmp_path / "out" / "a").recording.log
    # Rotating the section frame by 180 degrees about the origin and shifting by 200 m along x puts
    # an eastbound car at x' = 200 - x, y' = -y: on the westbound lane, heading west.
    turned = convert_ngsim(csv, road_net, tmp_path / "out" / "b", transform=(200.0, 0.0, np.pi)).recording.log
    assert turned["x"].to_numpy() == pytest.approx(200.0 - plain["x"].to_numpy(), abs=1e-6)
    assert turned["y"].to_numpy() == pytest.approx(-plain["y"].to_numpy(), abs=1e-6)
    assert np.abs(np.abs(turned["heading"].to_numpy()) - np.pi).max() < 1e-6


@pytest.mark.parametrize("column, value, words", [
    ("v_Class", "7", ["v_Class", "7 on line 2"]),
    ("Local_Y", "far", ["Local_Y", "'far' on line 2"]),
    ("v_length", "0", ["v_length", "positive"]),
])
def test_malformed_csv(tmp_path, column, value, words):
    csv = write_ngsim(tmp_path / "trajectories.csv", [CAR])
    df = pd.read_csv(csv, dtype=str)
    df.loc[0, column] = value
    df.to_csv(csv, index=False)
    with pytest.raises(DataError) as err:
        convert_ngsim(csv, tmp_path / "no.net.xml", tmp_path / "out" / "x")
    assert all(w in str(err.value) for w in ["trajectories.csv", *words]), str(err.value)
    assert not (tmp_path / "out").exists()


def test_repeated_vehicle_times_need_a_location_filter(tmp_path):
    csv = write_ngsim(tmp_path / "trajectories.csv", [CAR, {**CAR, "local_x_ft": 20.0}])
    with pytest.raises(DataError, match="one row per vehicle and time"):
        convert_ngsim(csv, tmp_path / "no.net.xml", tmp_path / "out" / "x")
    with pytest.raises(DataError, match="rows of location 'i-80'"):
        convert_ngsim(csv, tmp_path / "no.net.xml", tmp_path / "out" / "x", location="i-80")
