import numpy as np
import pandas as pd
import pytest

from sumo_scenarios.convert.samples import (
    TYPICAL_SIZE_M,
    fill_sizes,
    heading_from_motion,
    samples_to_log,
)
from sumo_scenarios.errors import DataError


def samples(t, x, heading, agent="a", **extra):
    n = len(t)
    return pd.DataFrame({"agent_id": agent, "kind": "car", "length": 4.0, "width": 2.0, "t": t, "x": x,
                         "y": np.zeros(n), "heading": heading, "speed": np.ones(n), **extra})


def test_steps_between_samples_are_interpolated_and_coinciding_ones_exact():
    t = np.arange(6) * 0.04  # 25 Hz: 0 .. 0.2 s
    log = samples_to_log(samples(t, 10.0 * t, np.zeros(6), vx=np.full(6, 10.0)), 0.04, 0.1)
    assert log["frame"].tolist() == [0, 1, 2]
    assert log["x"].to_numpy() == pytest.approx([0.0, 1.0, 2.0])  # 0.1 s lies between 0.08 and 0.12
    assert log["vx"].tolist() == [10.0, 10.0, 10.0]
    assert log["t"].to_numpy() == pytest.approx([0.0, 0.1, 0.2])


def test_headings_interpolate_the_short_way_round():
    t = np.array([0.0, 0.2])
    log = samples_to_log(samples(t, t, np.radians([179.0, -179.0])), 0.2, 0.1)
    assert abs(abs(log["heading"].iloc[1]) - np.pi) < 1e-9  # halfway is 180 degrees, not 0


def test_no_step_is_made_up_inside_a_gap():
    t = np.array([0.0, 0.1, 0.2, 0.6, 0.7])
    log = samples_to_log(samples(t, t, np.zeros(5)), 0.1, 0.1)
    assert log["frame"].tolist() == [0, 1, 2, 6, 7]


def test_time_zero_is_the_first_sample_of_any_agent():
    a = samples(np.array([5.0, 5.1]), np.zeros(2), np.zeros(2), agent="a")
    b = samples(np.array([5.2, 5.3]), np.zeros(2), np.zeros(2), agent="b")
    log = samples_to_log(pd.concat([a, b]), 0.1, 0.1)
    assert log.groupby("agent_id")["frame"].min().to_dict() == {"a": 0, "b": 2}


def test_sizes_of_pedestrians_and_bicycles_are_filled_but_not_of_cars():
    kind = pd.Series(["pedestrian", "bicycle", "car"])
    lengths, widths, filled = fill_sizes(kind, pd.Series([0.0, 0.0, 4.0]), pd.Series([0.0, 0.0, 1.8]), "f",
                                         lambda i: f"line {i + 2}")
    assert (lengths[0], widths[0]) == TYPICAL_SIZE_M["pedestrian"]
    assert (lengths[1], widths[1]) == TYPICAL_SIZE_M["bicycle"]
    assert filled == 2
    with pytest.raises(DataError, match="a positive size for a car.*line 4"):
        fill_sizes(kind, pd.Series([0.0, 0.0, 0.0]), pd.Series([0.0, 0.0, 1.8]), "f", lambda i: f"line {i + 2}")


def test_heading_from_motion_holds_through_stops_and_turns():
    t = np.arange(40) * 0.1
    x = np.minimum(t, 2.0) * 5.0  # 10 m east, then standing (with centimetre jitter)
    y = np.where(t > 2.0, 0.01 * np.sin(40 * t), 0.0)
    heading = heading_from_motion(np.stack([x, y], axis=1), default_rad=1.0)
    assert np.abs(heading).max() < 0.05
    circle = np.stack([np.cos(t), np.sin(t)], axis=1) * 20.0  # counter-clockwise: heading = t + 90 deg
    h = heading_from_motion(circle, default_rad=0.0)
    assert np.abs(np.angle(np.exp(1j * (h - (t + np.pi / 2)))))[1:-1].max() < 0.05
    assert heading_from_motion(np.zeros((3, 2)), default_rad=0.7).tolist() == [0.7, 0.7, 0.7]
