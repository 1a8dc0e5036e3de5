"""The trafficjams family: the simulated road is the road the highD converter rebuilds, the jams are
generated and labelled so, stop-and-go shows within a scenario, the NGSIM layers are test-only,
recorded and free of overlaps, the build is deterministic, and (slow) the full build's counts,
drivable-area shares and within-scenario stop-and-go share."""

import json
import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd
import pytest

from sumo_scenarios.errors import DataError
from sumo_scenarios.families_trafficjams import (
    JAM_EXTRACT,
    JAM_SOURCE,
    LOWER_MARKINGS_M,
    SECTION_M,
    SPEED_LIMIT_MPS,
    UPPER_MARKINGS_M,
    ZONE_SPEED_MPS,
    JamConfig,
    build_highway_net,
    build_jams,
    build_ngsim,
    ngsim_layers,
    simulate,
    stop_and_go,
    stop_and_go_shares,
    time_space_figure,
    write_demand,
)

MIN_TRAIN, MIN_TEST = 200, 40
MIN_STOP_AND_GO = 0.15
"""Of the generated scenarios, the share whose ego stops and goes again within its episode."""
MIN_GENERATED_INSIDE, MIN_RECORDED_INSIDE = 1.0, 0.99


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
    """One short generated recording: enough warm-up for the queue to reach the stretch, and enough
    recording for tracks that hold a whole episode."""
    return build_jams(tmp_path_factory.mktemp("jam"), JamConfig(recordings=1, duration_s=40.0, warmup_s=150.0,
                                                                include_ngsim=False))[0]


@pytest.mark.sumo
def test_a_short_jam_is_generated_highd_traffic_that_stops_and_goes(short_jam, tmp_path):
    meta = short_jam.meta
    assert (meta.family, meta.traffic, meta.split, meta.source) == ("trafficjams", "generated", "test", JAM_SOURCE)
    assert "GENERATED" in meta.notes and meta.source.startswith("SUMO-generated")
    quality = json.loads((short_jam.root / "quality.json").read_text())
    assert quality["inside_share"] >= 0.99 and quality["vehicle_overlapping_pairs"] == 0
    log = short_jam.log
    lower = log[np.cos(log["heading"]) > 0]
    assert (lower["speed"] < 2.0).any() and (lower["speed"] > 8.0).any()  # the waves reach the stretch
    assert {"car", "truck"} <= set(log["kind"])
    assert short_jam.scenarios
    for sc in short_jam.scenarios:  # the family's long episodes, not the default 8 s
        assert sc.end_s - sc.start_s == pytest.approx(JAM_EXTRACT.episode_s)
    shares = stop_and_go_shares(short_jam)
    assert shares["stop"] > 0 and shares["stop_and_go"] <= shares["stop"]
    png = time_space_figure(log, tmp_path / "ts.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_stop_and_go_share_counts_only_the_episode(tmp_path):
    """An ego that stops in its history, or goes again only after its episode, does not count."""
    from types import SimpleNamespace

    t = np.round(np.arange(0.0, 30.0, 0.1), 6)
    speeds = {
        "in": np.interp(t, [0, 3, 5, 9, 30], [10, 10, 0, 12, 12]),  # stops at 5 s, above 8 m/s by 8 s
        "late": np.interp(t, [0, 3, 5, 20, 30], [10, 10, 0, 12, 12]),  # above 8 m/s only after 15 s
        "history": np.interp(t, [0, 1.5, 3, 30], [0, 0, 12, 12]),  # stopped before start_s only
    }
    log = pd.concat([pd.DataFrame({"agent_id": a, "t": t, "speed": v}) for a, v in speeds.items()])
    scenarios = tuple(SimpleNamespace(ego_id=a, start_s=2.0, end_s=14.0, history_s=1.0) for a in speeds)
    shares = stop_and_go_shares(SimpleNamespace(log=log, scenarios=scenarios))
    assert shares == {"stop": pytest.approx(2 / 3), "stop_and_go": pytest.approx(1 / 3)}


def _box_row(agent, frame, x, y):
    return {"frame": frame, "t": frame * 0.1, "agent_id": agent, "kind": "car", "x": x, "y": y, "heading": 0.0,
            "speed": 0.0, "length": 4.0, "width": 2.0}


def test_layers_keep_overlapping_tracks_apart_most_conflicted_first():
    from sumo_scenarios.extract import overlapping_pairs

    rows = [
        # frame 0: 1 and 2 overlap; frame 1: 2 and 3 overlap; 4 never touches anyone.
        _box_row("1", 0, 0.0, 0.0), _box_row("2", 0, 2.0, 0.0), _box_row("3", 0, 50.0, 0.0), _box_row("4", 0, 0.0, 20.0),
        _box_row("1", 1, 100.0, 0.0), _box_row("2", 1, 50.0, 0.5), _box_row("3", 1, 51.0, 0.0),
        _box_row("4", 1, 0.0, 20.0),
    ]
    log = pd.DataFrame(rows)
    layers = ngsim_layers(log)
    # 2 has the most conflicts and opens layer 0; 1 and 3 each conflict with 2 only; 4 fits in layer 0.
    assert layers == [["2", "4"], ["1", "3"]]
    for layer in layers:
        assert overlapping_pairs(log[log["agent_id"].isin(layer)]).empty
    assert ngsim_layers(log) == layers


@pytest.mark.sumo
def test_ngsim_layers_are_recorded_test_only_and_never_overlap(tmp_path):
    from sumo_scenarios.extract import overlapping_pairs

    recs = build_ngsim(tmp_path)
    assert len(recs) > 1
    assert [r.meta.id for r in recs] == [f"ngsim-i80-l{k:02d}" for k in range(len(recs))]
    agents = [set(r.log["agent_id"]) for r in recs]
    assert sum(map(len, agents)) == len(set().union(*agents))  # each vehicle in one layer at most
    for rec in recs:
        assert (rec.meta.traffic, rec.meta.split, rec.meta.family) == ("recorded", "test", "trafficjams")
        assert "re-timing" in rec.meta.notes and "RECORDED" in rec.meta.notes
        assert len(set(rec.log["agent_id"])) >= 2
        assert overlapping_pairs(rec.log).empty
        assert {sc.split for sc in rec.scenarios} <= {"test"}
        assert json.loads((rec.root / "quality.json").read_text())["inside_share"] >= MIN_RECORDED_INSIDE
    assert sum(len(r.scenarios) for r in recs) > 100


def test_config_is_checked():
    with pytest.raises(DataError):
        JamConfig(recordings=0)


@pytest.fixture(scope="session")
def full_jams(tmp_path_factory):
    """The bundled build of the family (about 30 s on 2 cores), once per test session."""
    from sumo_scenarios.families_trafficjams import build_trafficjams

    return build_trafficjams(tmp_path_factory.mktemp("jams-full"))


@pytest.mark.sumo
@pytest.mark.slow
def test_the_full_build_has_enough_scenarios_and_stop_and_go(full_jams):
    counts = {"train": 0, "val": 0, "test": 0}
    generated_train = stop_and_go_n = generated_n = 0
    for rec in full_jams:
        counts[rec.meta.split] += len(rec.scenarios)
        inside = json.loads((rec.root / "quality.json").read_text())["inside_share"]
        if rec.meta.traffic == "generated":
            assert inside >= MIN_GENERATED_INSIDE, rec.meta.id
            generated_train += len(rec.scenarios) * (rec.meta.split == "train")
            stop_and_go_n += round(stop_and_go_shares(rec)["stop_and_go"] * len(rec.scenarios))
            generated_n += len(rec.scenarios)
        else:
            assert rec.meta.split == "test" and inside >= MIN_RECORDED_INSIDE, rec.meta.id
    assert generated_train >= MIN_TRAIN and counts["test"] >= MIN_TEST, counts
    assert counts["val"] > 0
    share = stop_and_go_n / generated_n
    print(f"trafficjams scenarios {counts}; stop-and-go within the episode: {share:.1%} of {generated_n}")
    assert share >= MIN_STOP_AND_GO
