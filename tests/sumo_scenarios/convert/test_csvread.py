import pandas as pd
import pytest

from sumo_scenarios.convert.csvread import parse_columns, read_csv
from sumo_scenarios.errors import DataError

COLUMNS = {"id": "int", "x": "float", "name": "str"}


def test_reads_only_the_named_columns_and_parses_them(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("id, x ,name,extra\n1,2.5,a,zzz\n2.0, -1e3 ,,zzz\n")
    df = read_csv(path, COLUMNS, what="test file")
    assert list(df.columns) == ["id", "x", "name"]
    assert df["id"].tolist() == [1, 2] and df["id"].dtype == "int64"
    assert df["x"].tolist() == [2.5, -1000.0]
    assert df["name"].tolist() == ["a", ""]


@pytest.mark.parametrize("text, words", [
    ("", ["empty file"]),
    ("id,x,name\n", ["at least one data row"]),
    ("id,y,name\n1,2,a\n", ["field 'x'", "columns ['id', 'y', 'name']"]),
    ("id,x,name\n1,2,a\n1.5,2,b\n", ["field 'id'", "an integer", "'1.5' on line 3"]),
    ("id,x,name\n1,nan,a\n", ["field 'x'", "a finite number", "'nan' on line 2"]),
    ("id,x,name\n1,-inf,a\n", ["'-inf' on line 2"]),
    ("id,x,name\n1,,a\n", ["'' on line 2"]),
])
def test_bad_files_name_the_file_column_and_line(tmp_path, text, words):
    path = tmp_path / "t.csv"
    path.write_text(text)
    with pytest.raises(DataError) as err:
        read_csv(path, COLUMNS, what="test file")
    for word in [str(path), *words]:
        assert word in str(err.value), str(err.value)


def test_missing_file(tmp_path):
    with pytest.raises(DataError, match="no such file"):
        read_csv(tmp_path / "none.csv", COLUMNS, what="test file")


def test_table_values_from_sqlite_are_checked_alike():
    raw = pd.DataFrame({"id": [1, 2], "x": [0.5, None], "name": ["a", "b"]})
    with pytest.raises(DataError, match="row 2 of table T"):
        parse_columns(raw, COLUMNS, "db.shf", lambda i: f"row {i + 1} of table T")
