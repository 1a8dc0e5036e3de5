"""The trafficjams family: the simulated road is the road the highD converter rebuilds, the jams are
generated and labelled so, stop-and-go shows, the NGSIM recording is test-only and recorded, the
build is deterministic, and (slow) the full build's counts and stop-and-go share."""

import json
import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd
import pytest

from sumo_scenarios.errors import DataError
from sumo_scenarios.families_trafficjams import (
    LOWER_MARKINGS_M,
    SECTION_M,
    SPEED_LIMIT_MPS,
    UPPER_MARKINGS_M,
    ZONE_SPEED_MPS,
    JamConfig,
    build_highway_net,
    build_jams,
    build_ngsim,
    simulate,
    stop_and_go,
    stop_and_go_shares,
    time_space_figure,
    write_demand,
)

MIN_TRAIN, MIN_TEST = 200, 40
MIN_STOP_AND_GO_ON_TRACK = 0.15


@pytest.fixture(scope="module")
def highway(tmp_path_factory):
    return build_highway_net(tmp_path_factory.mktemp("highway") / "highway.net.xml")


@pytest.mark.sumo
def test_the_recorded_stretch_is_the_road_the_converter_rebuilds(highway, tmp_path):
    from sumo_scenarios.convert.highd import highway_net
    from sumo_scenarios.roadmap import load_roadmap

    rebuilt = load_roadmap(highway_net(np.array(UPPER_MARKINGS_M), np.array(LOWER_MARKINGS_M), (-20.0, SECTION_M + 20),
                                       SPEED_LIMIT_MPS, tmp_path / "rebuilt.net.xml"))
    simulated = load_roadmap(highway)
    for ours, theirs in (("L_rec", "lower"), ("U_rec", "upper")):
        for i in range(3):
            a, b = simulated.lanes[f"{ours}_{i}"], rebuilt.lanes[f"{theirs}_{i}"]
            assert a.width_m == pytest.approx(b.width_m)
            # Same lane line: the same y along the stretch, heading the same way.
            assert np.abs(a.shape[:, 1] - b.shape[0, 1]).max() < 0.01, (ours, i)
            assert np.sign(np.diff(a.shape[[0, -1], 0])) == np.sign(np.diff(b.shape[[0, -1], 0]))


def test_the_zone_holds_traffic_at_seeded_times(tmp_path):
    def holds(seed):
        _, add = write_demand(tmp_path / f"r{seed}.rou.xml", tmp_path / f"z{seed}.add.xml", seed=seed, end_s=600.0)
        steps = ET.parse(add).getroot().find("variableSpeedSign").findall("step")
        return [(float(s.get("time")), float(s.get("speed"))) for s in steps]

    a = holds(1)
    assert a == holds(1) and a != holds(2)
    times, speeds = zip(*a, strict=True)
    assert list(times) == sorted(times) and times[-1] < 600.0 + 60.0
    assert set(speeds[1::2]) == {ZONE_SPEED_MPS} and set(speeds[::2]) == {round(SPEED_LIMIT_MPS, 3)}
    assert 6 <= len(a[1::2]) <= 14  # about one hold a minute


def test_stop_and_go_needs_a_stop_and_then_a_go():
    assert stop_and_go(np.array([12.0, 5.0, 1.0, 0.0, 3.0, 9.0]))
    assert not stop_and_go(np.array([12.0, 9.0, 5.0, 1.0, 0.5]))  # stops, never goes again
    assert not stop_and_go(np.array([9.0, 1.0]))  # goes, then stops: not a recovery
    assert not stop_and_go(np.array([3.0, 2.5, 9.0]))  # never below 2 m/s


@pytest.mark.sumo
def test_the_same_seed_gives_the_same_log(highway, tmp_path):
    runs = []
    for i, seed in enumerate((3, 3, 4)):
        (tmp_path / f"w{i}").mkdir()
        runs.append(simulate(highway, tmp_path / f"w{i}", seed=seed, duration_s=10.0, warmup_s=30.0))
    pd.testing.assert_frame_equal(runs[0], runs[1])
    assert not runs[0].equals(runs[2])
    assert np.allclose(runs[0]["t"], runs[0]["frame"] * 0.04)  # highD's 25 Hz
    assert np.diff(np.unique(runs[0]["t"])).min() == pytest.approx(0.04)


@pytest.fixture(scope="module")
def short_jam(tmp_path_factory):
    """One short generated recording: enough warm-up for the queue to reach the stretch."""
    return build_jams(tmp_path_factory.mktemp("jam"), JamConfig(recordings=1, duration_s=30.0, warmup_s=150.0,
                                                                include_ngsim=False))[0]


@pytest.mark.sumo
def test_a_short_jam_is_generated_highd_traffic_that_stops_and_goes(short_jam, tmp_path):
    meta = short_jam.meta
    assert (meta.family, meta.traffic, meta.split, meta.source) == ("trafficjams", "generated", "test", "highD")
    assert "GENERATED" in meta.notes
    quality = json.loads((short_jam.root / "quality.json").read_text())
    assert quality["inside_share"] >= 0.99 and quality["vehicle_overlapping_pairs"] == 0
    log = short_jam.log
    lower = log[np.cos(log["heading"]) > 0]
    assert (lower["speed"] < 2.0).any() and (lower["speed"] > 8.0).any()  # the waves reach the stretch
    assert {"car", "truck"} <= set(log["kind"])
    shares = stop_and_go_shares(short_jam)
    assert shares["stop"] > 0 and shares["stop_and_go_on_track"] <= shares["stop"]
    png = time_space_figure(log, tmp_path / "ts.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.sumo
def test_ngsim_is_recorded_and_test_only(tmp_path):
    rec = build_ngsim(tmp_path)
    assert (rec.meta.traffic, rec.meta.split, rec.meta.family) == ("recorded", "test", "trafficjams")
    assert rec.scenarios and {sc.split for sc in rec.scenarios} == {"test"}
    assert json.loads((rec.root / "quality.json").read_text())["inside_share"] >= 0.99


def test_config_is_checked():
    with pytest.raises(DataError):
        JamConfig(recordings=0)


@pytest.fixture(scope="session")
def full_jams(tmp_path_factory):
    """The bundled build of the family (about 40 s on 2 cores), once per test session."""
    from sumo_scenarios.families_trafficjams import build_trafficjams

    return build_trafficjams(tmp_path_factory.mktemp("jams-full"))


@pytest.mark.sumo
@pytest.mark.slow
def test_the_full_build_has_enough_scenarios_and_stop_and_go(full_jams):
    counts = {"train": 0, "val": 0, "test": 0}
    on_track = n = 0
    for rec in full_jams:
        counts[rec.meta.split] += len(rec.scenarios)
        if rec.meta.traffic == "generated":
            on_track += stop_and_go_shares(rec)["stop_and_go_on_track"] * len(rec.scenarios)
            n += len(rec.scenarios)
    assert counts["train"] >= MIN_TRAIN and counts["test"] >= MIN_TEST, counts
    assert counts["val"] > 0
    assert on_track / n >= MIN_STOP_AND_GO_ON_TRACK
