"""The paired comparison against a hand computation on rows written by hand."""

import numpy as np
import pandas as pd
import pytest

from eval.cli import main
from eval.compare import bootstrap_ci, compare, comparison_markdown, paired_episodes
from tests.eval.handmade import error_row, row, write_results

# Three scenarios of planner p under both traffic modes (seed 0), plus D that only ran under replay.
#   success  replay: A yes, B no, C yes   reactive: A yes, B yes, C no   -> B and C flip
#   risk     reactive is replay + 0.1 everywhere (a constant difference)
#   distance differences 1, 2 and 9 m
ROWS = [
    row("A", "p", "replay", 0, risk_factor=0.1, distance_m=100.0),
    row("B", "p", "replay", 0, success=False, progress=0.5, risk_factor=0.2, distance_m=50.0),
    row("C", "p", "replay", 0, risk_factor=0.3, distance_m=100.0),
    row("D", "p", "replay", 0),
    row("A", "p", "reactive", 0, risk_factor=0.2, distance_m=101.0),
    row("B", "p", "reactive", 0, risk_factor=0.3, distance_m=52.0),
    row("C", "p", "reactive", 0, success=False, progress=0.7, collision=True, collisions=1,
        risk_factor=0.4, distance_m=109.0),
    error_row("D", "p", "reactive", 0),
    row("A", "q", "replay", 0, progress=0.4, success=False),
]


def test_pairs_only_episodes_that_ran_under_both_modes():
    pairs = paired_episodes(pd.DataFrame(ROWS), "traffic", "replay", "reactive")
    assert list(pairs["scenario_id"]) == ["A", "B", "C"]  # D errored under reactive, q never ran reactive


def test_differences_and_flips_match_the_hand_computation():
    c = compare(pd.DataFrame(ROWS), by="traffic", a="replay", b="reactive")
    d = c.differences.set_index("metric")
    assert (d["pairs"] == 3).all() and set(d["planner"]) == {"p"}
    assert d.loc["success", "diff"] == pytest.approx(0.0)  # +100 for B, -100 for C
    assert d.loc["progress", "diff"] == pytest.approx(100 * (0.5 - 0.3) / 3)  # B +0.5, C -0.3
    assert d.loc["collision", "diff"] == pytest.approx(100 / 3)
    risk = d.loc["risk factor"]
    assert risk["diff"] == pytest.approx(0.1)
    assert risk["ci_low"] == pytest.approx(0.1) and risk["ci_high"] == pytest.approx(0.1)
    dist = d.loc["distance"]
    assert dist["diff"] == pytest.approx(4.0)
    assert 1.0 <= dist["ci_low"] < 4.0 < dist["ci_high"] <= 9.0
    flips = c.flips.set_index("scenario_id")
    assert sorted(flips.index) == ["B", "C"]
    assert (flips.loc["B", "a"], flips.loc["B", "b"]) == ("failure", "success")
    assert (flips.loc["C", "a"], flips.loc["C", "b"]) == ("success", "failure")


def test_bootstrap_is_reproducible_and_brackets_the_mean():
    values = np.array([0.0, 1.0, 3.0, 4.0, 10.0])
    assert bootstrap_ci(values) == bootstrap_ci(values)
    lo, hi = bootstrap_ci(values)
    assert values.min() <= lo < values.mean() < hi <= values.max()


def test_compare_by_planner_and_the_command(tmp_path, capsys):
    c = compare(pd.DataFrame(ROWS), by="planner", a="p", b="q")
    d = c.differences.set_index("metric")
    assert d.loc["progress", "pairs"] == 1 and d.loc["progress", "diff"] == pytest.approx(-60.0)
    write_results(tmp_path, ROWS)
    assert main(["compare", str(tmp_path), "--a", "replay", "--b", "reactive"]) == 0
    out = capsys.readouterr().out
    assert "Success flips (2)" in out and "| fam | B | p | 0 | failure | success |" in out
    assert (tmp_path / "compare-traffic-reactive-vs-replay.md").is_file()
    assert main(["compare", str(tmp_path), "--a", "replay", "--b", "nonsense"]) == 2  # a DataError names it


def test_no_pairs_when_nothing_ran():
    c = compare(pd.DataFrame([error_row("A", "p", "replay", 0), error_row("A", "p", "reactive", 0)]))
    assert c.differences.empty and c.flips.empty


def test_an_episode_that_ran_once_is_paired_once_with_the_mean_of_the_other_sides_seeds():
    once = {"seed_independent": True}
    rows = [row("A", "p", "replay", 0, distance_m=100.0, **once), row("B", "p", "replay", 0, distance_m=50.0, **once)]
    rows += [row("A", "p", "reactive", s, distance_m=100.0 + 3 * s, success=s != 2) for s in (0, 1, 2)]
    rows += [row("B", "p", "reactive", s, distance_m=50.0) for s in (0, 1, 2)]
    c = compare(pd.DataFrame(rows), by="traffic", a="replay", b="reactive")
    d = c.differences.set_index("metric")
    assert (d["pairs"] == 2).all()  # two scenarios, not six copies of the replay episodes
    assert d.loc["distance", "diff"] == pytest.approx((3.0 + 0.0) / 2)  # A: mean(100, 103, 106) - 100
    assert d.loc["success", "diff"] == pytest.approx(100 * (-1 / 3) / 2)
    assert c.flips[["scenario_id", "seed", "a", "b"]].values.tolist() == [["A", "all", "success", "67% success"]]
    assert "2 independent pairs" in comparison_markdown(c)
