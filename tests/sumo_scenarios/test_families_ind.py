"""The ind family: real inD geometry, generated traffic on every turn, labelled as generated, the
drivable-area share, determinism, and (slow) the counts of the full build."""

import json

import pandas as pd
import pytest

from sumo_scenarios.errors import DataError
from sumo_scenarios.families_ind import (
    DRIVER_TYPES,
    LOCATIONS,
    IndConfig,
    build_ind,
    simulate,
    split_of,
    turns,
)

MIN_INSIDE_SHARE = 0.99
MIN_TRAIN, MIN_TEST = 300, 60


@pytest.fixture(scope="module")
def nets(tmp_path_factory):
    """Each location's net as the inD converter builds it from the .xodr."""
    from sumo_scenarios.convert.ind import prepare_map

    out = tmp_path_factory.mktemp("ind-nets")
    return {name: prepare_map(loc.map_path, out / f"{name}.net.xml", origin_latlon=loc.origin_latlon,
                              utm_offset_xy=None)[0] for name, loc in LOCATIONS.items()}


@pytest.mark.sumo
def test_every_turn_of_every_intersection_gets_a_route(nets):
    import sumolib

    expected_arms = {"heckstrasse": 3, "bendplatz": 4, "frankenberg": 4}
    for name, net_path in nets.items():
        moves = turns(net_path)
        arms = expected_arms[name]
        assert len(moves) == arms * (arms - 1), name  # every arm to every other arm, no U-turn
        net = sumolib.net.readNet(str(net_path))
        for a, b in moves:
            assert net.getEdge(b) in net.getEdge(a).getOutgoing()
            assert net.getEdge(a).getFromNode() != net.getEdge(b).getToNode()


@pytest.mark.sumo
def test_the_maps_have_no_place_to_walk(nets):
    """Why the family has no pedestrians: IGP2's maps are driving lanes only (if a map gains
    sidewalks, this fails and pedestrians should be added)."""
    import sumolib

    for name, net_path in nets.items():
        net = sumolib.net.readNet(str(net_path), withInternal=True, withPedestrianConnections=True)
        walkable = [lane.getID() for e in net.getEdges(withInternal=True) for lane in e.getLanes()
                    if lane.allows("pedestrian")]
        assert walkable == [], name


def test_utm_origins_are_lanelet2s_projection_of_the_origins():
    from lanelet2.core import GPSPoint
    from lanelet2.io import Origin
    from lanelet2.projection import UtmProjector

    for loc in LOCATIONS.values():
        lat, lon = loc.origin_latlon
        p = UtmProjector(Origin(lat, lon), False, False).forward(GPSPoint(lat, lon, 0.0))
        assert (p.x, p.y) == pytest.approx(loc.utm_origin_xy, abs=0.01), loc.name


def test_splits_give_every_location_train_val_and_test():
    assert [split_of(k, 5) for k in range(5)] == ["train", "train", "train", "val", "test"]
    assert [split_of(k, 2) for k in range(2)] == ["train", "test"]
    assert split_of(0, 1) == "test"
    with pytest.raises(DataError):
        IndConfig(locations=("aseag",))


def test_driver_types_differ_and_their_probabilities_sum_to_one():
    assert sum(float(t["probability"]) for t in DRIVER_TYPES) == pytest.approx(1.0)
    for key in ("accel", "decel", "tau", "minGap", "speedFactor", "sigma"):
        assert len({t[key] for t in DRIVER_TYPES if t["vClass"] == "passenger"}) == 3, key
    assert {t["vClass"] for t in DRIVER_TYPES} == {"passenger", "truck", "bus"}


@pytest.mark.sumo
def test_the_same_seed_gives_the_same_log_and_another_seed_another(nets, tmp_path):
    loc = LOCATIONS["bendplatz"]
    runs = [simulate(nets["bendplatz"], loc, tmp_path / f"r{i}.rou.xml", seed=seed, duration_s=20.0, warmup_s=5.0)
            for i, seed in enumerate((7, 7, 8))]
    pd.testing.assert_frame_equal(runs[0], runs[1])
    assert not runs[0].equals(runs[2])
    assert runs[0]["t"].min() == 0.0 and runs[0]["t"].diff().max() <= 0.04 + 1e-9  # 25 Hz, after the warm-up


@pytest.mark.sumo
def test_a_short_build_is_labelled_generated_and_stays_on_the_road(tmp_path):
    config = IndConfig(locations=("frankenberg",), recordings_per_location=1, duration_s=40.0, warmup_s=10.0)
    (rec,) = build_ind(tmp_path, config)
    assert rec.root == tmp_path / "ind" / "ind-frankenberg-01"
    meta = rec.meta
    assert (meta.family, meta.traffic, meta.split, meta.frame_rate_hz) == ("ind", "generated", "test", 10.0)
    assert meta.source == "SUMO-generated traffic on the real inD Frankenberg geometry (IGP2 OpenDRIVE map)"
    assert "GENERATED" in meta.notes and "recorded" not in meta.source.lower()
    assert meta.origin_latlon == pytest.approx(LOCATIONS["frankenberg"].origin_latlon)
    quality = json.loads((rec.root / "quality.json").read_text())
    assert quality["inside_share"] >= MIN_INSIDE_SHARE
    assert rec.scenarios and {sc.split for sc in rec.scenarios} == {"test"}
    assert {"car", "truck"} <= set(rec.log["kind"])


@pytest.fixture(scope="session")
def full_ind(tmp_path_factory):
    """The bundled build of the family (about 25 s on 2 cores), once per test session."""
    return build_ind(tmp_path_factory.mktemp("ind-full"))


@pytest.mark.sumo
@pytest.mark.slow
def test_the_full_build_has_enough_scenarios_in_every_split(full_ind):
    counts = {"train": 0, "val": 0, "test": 0}
    splits_of = {name: set() for name in LOCATIONS}
    for rec in full_ind:
        counts[rec.meta.split] += len(rec.scenarios)
        splits_of[rec.meta.id.split("-")[1]].add(rec.meta.split)
        assert json.loads((rec.root / "quality.json").read_text())["inside_share"] >= MIN_INSIDE_SHARE, rec.meta.id
    assert counts["train"] >= MIN_TRAIN and counts["test"] >= MIN_TEST, counts
    assert all(s == {"train", "val", "test"} for s in splits_of.values()), splits_of
