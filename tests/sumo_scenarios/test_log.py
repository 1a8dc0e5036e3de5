import numpy as np
import pandas as pd
import pytest

from sumo_scenarios.errors import DataError
from sumo_scenarios.log import read_log, validate_log, write_log


def log(**overrides):
    df = pd.DataFrame({
        "frame": [0, 0, 1], "t": [0.0, 0.0, 0.1], "agent_id": ["a", "b", "a"], "kind": ["car", "pedestrian", "car"],
        "x": [0.0, 5.0, 1.0], "y": [0.0, 1.0, 0.0], "heading": [0.0, 1.0, 0.0], "speed": [10.0, 1.0, 10.0],
        "length": [4.5, 0.5, 4.5], "width": [1.8, 0.5, 1.8],
    })
    for k, v in overrides.items():
        df[k] = v
    return df


def test_round_trip(tmp_path):
    path = write_log(log(), tmp_path / "log.parquet")
    back = read_log(path)
    pd.testing.assert_frame_equal(back, validate_log(log()))
    assert back["frame"].dtype == np.int64 and back["x"].dtype == np.float64


def test_missing_column_names_file_and_column(tmp_path):
    log().drop(columns=["speed"]).to_parquet(tmp_path / "bad.parquet")
    with pytest.raises(DataError, match=r"bad\.parquet: field 'speed'"):
        read_log(tmp_path / "bad.parquet")


def test_missing_file_is_named(tmp_path):
    with pytest.raises(DataError, match=r"nothere\.parquet"):
        read_log(tmp_path / "nothere.parquet")


@pytest.mark.parametrize(("column", "values", "message"), [
    ("x", [0.0, np.nan, 1.0], "finite"),
    ("y", [0.0, np.inf, 1.0], "finite"),
    ("speed", ["fast", "1", "2"], "a number"),
    ("kind", ["car", "tank", "car"], "one of"),
    ("length", [4.5, 0.0, 4.5], "positive"),
    ("agent_id", ["a", "a", "a"], "one row per agent"),
])
def test_bad_values_are_refused_with_their_column(column, values, message):
    with pytest.raises(DataError, match=f"field '{column}'.*{message}"):
        validate_log(log(**{column: values}))


def test_empty_log_is_refused():
    with pytest.raises(DataError, match="at least one row"):
        validate_log(log().iloc[:0])
