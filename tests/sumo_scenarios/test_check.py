import json
import shutil

import numpy as np
import pandas as pd
import pytest

from sumo_scenarios.check import check_recording


@pytest.fixture
def copy_of_tiny(tiny_recording, tmp_path):
    """A writable copy of the tiny recording, to break in one way per test."""
    root = tmp_path / "tiny-cross"
    shutil.copytree(tiny_recording.root, root)
    return root


def edit_log(root, change):
    log = pd.read_parquet(root / "log.parquet")
    change(log).to_parquet(root / "log.parquet", index=False)


def edit_scenarios(root, change):
    doc = json.loads((root / "recording.json").read_text())
    change(doc["scenarios"])
    (root / "recording.json").write_text(json.dumps(doc))


@pytest.mark.sumo
def test_a_good_recording_passes(tiny_recording):
    report = check_recording(tiny_recording.root)
    assert report.ok and report.errors == ()
    assert report.figures["vehicle_inside_share"] == 1.0
    assert "OK" in report.format()


def _nan(log):
    log.loc[5, "x"] = np.nan
    return log


def _duplicate(log):
    log.loc[len(log)] = log.loc[3]
    return log


def _unknown_kind(log):
    log["kind"] = log["kind"].astype(object)
    log.loc[2, "kind"] = "tram"
    return log


def _off_map(log):
    log["x"] = log["x"] + 5000.0
    return log


def _drop_column(log):
    return log.drop(columns=["heading"])


@pytest.mark.sumo
@pytest.mark.parametrize("change, words", [
    (_nan, ["column x", "no finite number", "row 5"]),
    (_duplicate, ["duplicate (frame, agent_id)"]),
    (_unknown_kind, ["unknown kind(s) tram"]),
    (_off_map, ["drivable area", "in the log's frame"]),
    (_drop_column, ["missing column(s) heading"]),
])
def test_log_problems_are_errors(copy_of_tiny, change, words):
    edit_log(copy_of_tiny, change)
    report = check_recording(copy_of_tiny)
    assert not report.ok
    text = report.format()
    for word in words:
        assert word in text, text


@pytest.mark.sumo
def test_gaps_are_warnings(copy_of_tiny):
    def gap(log):
        first = log["agent_id"].iloc[0]
        frames = log.loc[log["agent_id"] == first, "frame"]
        return log.drop(index=log.index[(log["agent_id"] == first) & (log["frame"] == frames.max() - 5)])

    edit_log(copy_of_tiny, gap)
    report = check_recording(copy_of_tiny)
    assert any("time gap" in w for w in report.warnings)


@pytest.mark.sumo
def test_scenario_windows_must_lie_inside_the_ego_track(copy_of_tiny):
    def late(scenarios):
        scenarios[0]["end_s"] = 999.0
        scenarios[1]["ego_id"] = "nobody"
        scenarios[2]["route_lanes"] = ["no_such_lane"]

    edit_scenarios(copy_of_tiny, late)
    text = check_recording(copy_of_tiny).format()
    assert "window (history included) outside the ego's gap-free track" in text
    assert "ego missing from the log" in text
    assert "route lanes missing from the net" in text


@pytest.mark.sumo
def test_an_ego_overlapping_another_agent_at_the_start_is_an_error(copy_of_tiny, tiny_recording):
    sc = tiny_recording.scenarios[0]
    log = tiny_recording.log
    frame = int(round(sc.start_s * 10))
    ego = log[(log["agent_id"] == sc.ego_id) & (log["frame"] == frame)].iloc[0]
    other = log[(log["agent_id"] != sc.ego_id) & (log["frame"] == frame)]["agent_id"].iloc[0]

    def collide(df):
        rows = (df["agent_id"] == other) & (df["frame"] == frame)
        df.loc[rows, ["x", "y"]] = [ego["x"] + 1.0, ego["y"]]
        return df

    edit_log(copy_of_tiny, collide)
    report = check_recording(copy_of_tiny)
    assert any("ego overlaps another agent at the start" in e and sc.id in e for e in report.errors)


def test_a_directory_that_is_no_recording(tmp_path):
    report = check_recording(tmp_path)
    assert not report.ok and "recording.json" in report.errors[0]
