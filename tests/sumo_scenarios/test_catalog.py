"""The cache layout and the ways of naming scenarios, on a cache written by hand (no SUMO needed)."""

from pathlib import Path

import pandas as pd
import pytest

from sumo_scenarios import catalog
from sumo_scenarios.catalog import (
    cache_dir,
    list_recordings,
    resolve_scenario,
    select_scenarios,
    summary,
)
from sumo_scenarios.errors import DataError
from sumo_scenarios.recording import RecordingMeta, Scenario, write_recording

LOG = pd.DataFrame({"frame": [0], "t": [0.0], "agent_id": ["a"], "kind": ["car"], "x": [0.0], "y": [0.0],
                    "heading": [0.0], "speed": [0.0], "length": [4.0], "width": [1.8]})


def add_recording(cache: Path, family: str, rec_id: str, split: str, egos: list[str], traffic="recorded"):
    net = cache.parent / f"{rec_id}.net.xml"
    net.write_text("<net/>")  # catalog never reads the net
    meta = RecordingMeta(id=rec_id, family=family, source="hand", traffic=traffic, frame_rate_hz=10.0,
                         map_file="map.net.xml", licence="CC0", split=split)
    scenarios = [Scenario(id=f"{rec_id}/{e}@1.0", recording_id=rec_id, ego_id=e, start_s=1.0, end_s=9.0,
                          history_s=1.0, goal_xy=(0.0, 0.0), goal_heading_rad=0.0, route_lanes=("l",), split=split)
                 for e in egos]
    return write_recording(cache / family / rec_id, meta, LOG, net, scenarios)


@pytest.fixture
def cache(tmp_path):
    root = tmp_path / "cache"
    add_recording(root, "ind", "ind-01", "train", ["v2", "v1"])
    add_recording(root, "ind", "ind-02", "test", ["v1", "v3", "v2"])
    add_recording(root, "ind", "ind-03", "test", ["v9"])
    add_recording(root, "jam", "jam-a", "test", ["car7"], traffic="generated")
    (root / "ind" / ".ind-04.partial").mkdir()  # a build in progress is invisible
    return root


def ids(pairs):
    return [sc.id for _, sc in pairs]


def test_cache_dir_comes_from_the_environment_or_home(monkeypatch, tmp_path):
    monkeypatch.setenv("CONPLAN_CACHE", str(tmp_path / "c"))
    assert cache_dir() == tmp_path / "c"
    monkeypatch.delenv("CONPLAN_CACHE")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_dir() == tmp_path / "home" / ".cache" / "conplan"


def test_list_recordings_by_family_and_id(cache, monkeypatch):
    assert [r.meta.id for r in list_recordings(cache)] == ["ind-01", "ind-02", "ind-03", "jam-a"]
    assert [r.meta.id for r in list_recordings(cache, "jam")] == ["jam-a"]
    assert list_recordings(cache, "nothing") == []
    monkeypatch.setenv("CONPLAN_CACHE", str(cache))
    assert len(list_recordings()) == 4


def test_resolve_by_id_directory_or_path_and_id(cache):
    rec, sc = resolve_scenario("ind-02/v3@1.0", cache)
    assert (rec.meta.id, sc.ego_id) == ("ind-02", "v3")
    rec, sc = resolve_scenario(str(cache / "ind" / "ind-02"), cache)
    assert sc.id == "ind-02/v1@1.0"  # the recording's first scenario
    rec, sc = resolve_scenario(f"{cache / 'jam' / 'jam-a'}#jam-a/car7@1.0")
    assert sc.ego_id == "car7"
    rec, sc = resolve_scenario("ind-02", cache)  # a recording id: its first scenario
    assert (rec.meta.id, sc.id) == ("ind-02", "ind-02/v1@1.0")


@pytest.mark.parametrize("ref", ["ind-02/v4@1.0", "nope/v1@1.0", "just-words", "/no/such/dir#x/y@1.0"])
def test_an_unknown_reference_says_how_to_list_scenarios(cache, ref):
    with pytest.raises(DataError) as err:
        resolve_scenario(ref, cache)
    assert ref in str(err.value) or "no such" in str(err.value)
    if not ref.startswith("/no/such"):
        assert "conplan scenarios list" in str(err.value)


def test_select_families_splits_and_ids_sorted_without_duplicates(cache):
    assert ids(select_scenarios("jam", cache)) == ["jam-a/car7@1.0"]
    assert ids(select_scenarios("ind:test", cache)) == ["ind-02/v1@1.0", "ind-02/v2@1.0", "ind-02/v3@1.0",
                                                        "ind-03/v9@1.0"]
    both = select_scenarios("jam:test, ind:train,ind-01/v1@1.0", cache)
    assert ids(both) == ["ind-01/v1@1.0", "ind-01/v2@1.0", "jam-a/car7@1.0"]
    assert all(rec.meta.id == sc.recording_id for rec, sc in both)
    whole = select_scenarios(f"{cache / 'ind' / 'ind-02'},jam", cache)
    assert ids(whole) == ["ind-02/v1@1.0", "ind-02/v2@1.0", "ind-02/v3@1.0", "jam-a/car7@1.0"]


def test_select_n_is_a_fixed_spread_subset(cache, monkeypatch):
    everything = ids(select_scenarios("ind", cache))
    two = ids(select_scenarios("ind:2", cache))
    assert len(two) == 2 and set(two) <= set(everything) and two == sorted(two)
    assert two == ids(select_scenarios("ind:2", cache))
    assert ids(select_scenarios("ind:test:100", cache)) == ids(select_scenarios("ind:test", cache))
    monkeypatch.setattr(catalog, "SUBSET_SEED", 12345)
    subsets = {tuple(ids(select_scenarios("ind:3", cache)))}
    for seed in range(20):
        monkeypatch.setattr(catalog, "SUBSET_SEED", seed)
        subsets.add(tuple(ids(select_scenarios("ind:3", cache))))
    assert len(subsets) > 1  # the subset is a draw, not the first N by id


@pytest.mark.parametrize("selection", ["ind:val", "missing", "ind:bogus", "ind:test:0", "ind:test:2:3", " , "])
def test_a_selection_that_matches_nothing_is_an_error(cache, selection):
    with pytest.raises(DataError):
        select_scenarios(selection, cache)


def test_summary_lists_every_recording(cache):
    rows = summary(cache)
    assert rows[0] == {"family": "ind", "recording": "ind-01", "traffic": "recorded", "split": "train", "scenarios": 2}
    assert [(r["recording"], r["traffic"], r["scenarios"]) for r in rows[1:]] == [
        ("ind-02", "recorded", 3), ("ind-03", "recorded", 1), ("jam-a", "generated", 1)]
