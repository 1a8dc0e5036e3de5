import json
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from sumo_scenarios.convert.samples import TYPICAL_SIZE_M
from sumo_scenarios.convert.smarts import convert_smarts
from sumo_scenarios.errors import DataError
from sumo_scenarios.extract import overlapping_pairs
from tests.sumo_scenarios.convert.files import write_shf

I80 = Path("/work/shared/data/ngsim_i80")
needs_i80 = pytest.mark.skipif(not (I80 / "i80_0400-0415_200veh.shf").is_file(), reason="the I-80 history is not here")


@pytest.fixture(scope="module")
def i80(tmp_path_factory):
    return convert_smarts(I80 / "i80_0400-0415_200veh.shf", I80 / "i80.net.xml",
                          tmp_path_factory.mktemp("out") / "i80_0400")


@needs_i80
@pytest.mark.sumo
@pytest.mark.slow
def test_real_i80_history_lies_on_its_net(i80):
    q = i80.report.quality
    print(f"I-80 positions inside the drivable area: {q.inside_share:.2%} ({q.positions_inside} of "
          f"{q.vehicle_positions}); tracks map-matched: {q.matched_share:.1%}")
    assert q.inside_share >= 0.9
    assert q.vehicle_tracks == 200 and i80.recording.meta.source == "SMARTS"
    # SMARTS heading 0 = north, counter-clockwise: I-80 runs east here, so conplan headings are near 0.
    assert np.median(np.abs(i80.recording.log["heading"].to_numpy())) < 0.1


@needs_i80
@pytest.mark.sumo
@pytest.mark.slow
def test_overlapping_pairs_of_the_log_are_counted_and_stored(i80):
    log = i80.recording.log
    pairs = overlapping_pairs(log).drop_duplicates(["agent_a", "agent_b"])
    q = i80.report.quality
    print(f"I-80 agent pairs overlapping in some frame: {q.overlapping_pairs}")
    assert q.overlapping_pairs == len(pairs)
    stored = json.loads((i80.recording.root / "quality.json").read_text())
    assert stored["overlapping_pairs"] == q.overlapping_pairs
    # The file starts every one of its 200 vehicles at the same instant near the section entry (a
    # SMARTS stress test), so it overlaps heavily; a log of real, simultaneous traffic would not.
    first = log[log["frame"] == 0]
    assert (first["x"] < 0.5).sum() > 150


def simple_history(path, vehicles=None, rows=None):
    vehicles = vehicles if vehicles is not None else [(1, 2, 4.5, 1.8, None, 0), (2, 4, 0.0, 0.0, None, 0)]
    if rows is None:
        rows = [(1, 3.0 + 0.1 * k, 10.0 + k, -1.6, -np.pi / 2, 10.0, 0) for k in range(60)]
        rows += [(2, 3.0 + 0.1 * k, 40.0, -6.0 + 0.1 * k, 0.0, 1.0, 0) for k in range(60)]
    return write_shf(path, vehicles, rows)


@pytest.mark.sumo
def test_headings_turn_from_north_based_and_types_map(tmp_path, road_net):
    shf = simple_history(tmp_path / "h.shf")
    log = convert_smarts(shf, road_net, tmp_path / "out" / "h").recording.log
    car = log[log["agent_id"] == "1"]
    assert np.abs(car["heading"].to_numpy()).max() < 1e-9  # -pi/2 from north is east
    walker = log[log["agent_id"] == "2"]
    assert walker["heading"].to_numpy() == pytest.approx(np.pi / 2)  # 0 from north is north
    assert set(walker["kind"]) == {"pedestrian"}
    assert (walker["length"].iloc[0], walker["width"].iloc[0]) == TYPICAL_SIZE_M["pedestrian"]
    # Time 0 is the history's first sim_time (3.0 s); centres are kept as they are.
    assert car["frame"].min() == 0 and car["x"].iloc[0] == pytest.approx(10.0)
    assert len(car) == 60


@pytest.mark.parametrize("breaker, words", [
    (lambda p: sqlite3.connect(p).execute("DROP TABLE Trajectory").connection.commit(),
     ["Trajectory", "no such table"]),
    (lambda p: sqlite3.connect(p).execute("UPDATE Vehicle SET type = 9 WHERE id = 2").connection.commit(),
     ["Vehicle.type", "9 in row 2"]),
    (lambda p: sqlite3.connect(p).execute("UPDATE Trajectory SET speed = NULL WHERE vehicle_id = 1 AND "
                                          "sim_time < 3.05").connection.commit(),
     ["speed", "a finite number", "row 1 of table Trajectory"]),
    (lambda p: sqlite3.connect(p).execute("DELETE FROM Vehicle WHERE id = 2").connection.commit(),
     ["Trajectory.vehicle_id", "a vehicle of table Vehicle"]),
    (lambda p: open(p, "wb").write(b"not a database at all" * 100), ["SQLite"]),
])
def test_malformed_history(tmp_path, breaker, words):
    shf = simple_history(tmp_path / "h.shf")
    breaker(shf)
    with pytest.raises(DataError) as err:
        convert_smarts(shf, tmp_path / "no.net.xml", tmp_path / "out" / "h")
    assert all(w in str(err.value) for w in ["h.shf", *words]), str(err.value)
    assert not (tmp_path / "out").exists()


@pytest.mark.sumo
def test_only_the_vehicles_asked_for_are_converted(tmp_path, road_net):
    shf = simple_history(tmp_path / "h.shf")
    result = convert_smarts(shf, road_net, tmp_path / "out" / "h", vehicle_ids=[2])
    assert set(result.recording.log["agent_id"]) == {"2"}
    assert "1 of its 2 vehicles" in result.report.notes[0]
    with pytest.raises(DataError) as err:
        convert_smarts(shf, road_net, tmp_path / "out" / "h7", vehicle_ids=[2, 7])
    assert all(w in str(err.value) for w in ["h.shf", "Vehicle.id", "[7] not in it"]), str(err.value)
    assert not (tmp_path / "out" / "h7").exists()
