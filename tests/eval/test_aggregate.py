"""The results table against a hand computation on rows written by hand."""

import math

import pandas as pd
import pytest

from eval.aggregate import seed_metrics, summary_table
from eval.cli import main
from tests.eval.handmade import error_row, row, write_results

# Two seeds of planner p under replay, two episodes each, and one error row:
#   seed 0: A progress 1.0, success, 100 m;  B progress 0.5, two agents hit (at fault), off-road, 50 m
#   seed 1: A progress 0.8, success, 80 m;   B progress 0.6, stuck, 60 m
ROWS = [
    row("A", "p", "replay", 0, progress=1.0, distance_m=100.0, risk_factor=0.1),
    row("B", "p", "replay", 0, progress=0.5, success=False, collision=True, collisions=2, at_fault_collision=True,
        offroad=True, distance_m=50.0, risk_factor=0.3, first_collision_step=12),
    row("A", "p", "replay", 1, progress=0.8, distance_m=80.0, risk_factor=0.2),
    row("B", "p", "replay", 1, progress=0.6, success=False, stuck=True, distance_m=60.0, risk_factor=0.0),
    error_row("C", "p", "replay", 1),
    row("A", "p", "reactive", 0, progress=0.9, distance_m=90.0, planner_time_p50_ms=3.0, planner_time_p95_ms=5.0),
]


def sample_std(a: float, b: float) -> float:
    return abs(a - b) / math.sqrt(2.0)  # the ddof-1 standard deviation of two values


def test_per_seed_metrics_follow_the_definitions():
    s = seed_metrics(pd.DataFrame(ROWS)).set_index(["traffic", "seed"])
    assert s.loc[("replay", 0), "progress_pct"] == pytest.approx(75.0)
    assert s.loc[("replay", 0), "mdbc_m"] == pytest.approx(150.0 / 2)  # 150 m over 2 agents hit
    assert not s.loc[("replay", 0), "mdbc_lower_bound"]
    assert s.loc[("replay", 1), "mdbc_m"] == pytest.approx(140.0)  # no collision: the total distance
    assert s.loc[("replay", 1), "mdbc_lower_bound"]
    assert s.loc[("replay", 1), "episodes"] == 2  # the error row is not an episode that ran


def test_table_is_the_mean_and_std_across_seeds():
    t = summary_table(pd.DataFrame(ROWS)).set_index("traffic")
    r = t.loc["replay"]
    assert r["progress_pct_mean"] == pytest.approx(72.5)
    assert r["progress_pct_std"] == pytest.approx(sample_std(75.0, 70.0))
    assert r["success_pct_mean"] == pytest.approx(50.0) and r["success_pct_std"] == pytest.approx(0.0)
    assert r["collision_pct_mean"] == pytest.approx(25.0)
    assert r["collision_pct_std"] == pytest.approx(sample_std(50.0, 0.0))
    assert r["mdbc_m_mean"] == pytest.approx((75.0 + 140.0) / 2) and r["mdbc_lower_bound"]
    assert r["outside_road_pct_mean"] == pytest.approx(25.0)
    assert r["risk_factor_mean"] == pytest.approx((0.2 + 0.1) / 2)
    assert r["at_fault_pct_mean"] == pytest.approx(25.0) and r["stuck_pct_mean"] == pytest.approx(25.0)
    assert (r["errors"], r["episodes"], r["seeds"]) == (1, 4, 2)
    one = t.loc["reactive"]
    assert one["progress_pct_mean"] == pytest.approx(90.0) and math.isnan(one["progress_pct_std"])
    assert one["latency_p50_ms"] == pytest.approx(3.0) and one["latency_p95_ms"] == pytest.approx(5.0)


def test_table_command_prints_and_writes_the_paper_layout(tmp_path, capsys):
    write_results(tmp_path, ROWS)
    assert main(["table", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    md = (tmp_path / "table.md").read_text()
    assert out.strip() == md.strip()
    header = next(line for line in md.splitlines() if line.startswith("| Dataset"))
    assert [h.strip() for h in header.strip("|").split("|")] == [
        "Dataset", "Planner", "Traffic", "Progress rate (%)", "Success rate (%)", "Collision rate (%)",
        "MDBC (m)", "Outside road (%)", "Risk factor"]
    replay = next(line for line in md.splitlines() if "| replay |" in line)
    assert "72.5 ± 3.5" in replay and ">=107.5 ± 46.0" in replay  # (140 - 75) / sqrt 2 = 45.96
    csv = pd.read_csv(tmp_path / "table.csv")
    assert set(csv["traffic"]) == {"replay", "reactive"}
    assert csv.set_index("traffic").loc["replay", "errors"] == 1


HANDOVER = {"kept_replayed": 1, "vanished": 0, "left_net": 1, "release_overlaps": 0, "emergency_brakes": 1}


def test_handover_figures_are_summed_per_group_and_drift_is_weighted_by_vehicles():
    rows = pd.DataFrame([
        row("A", "p", "reactive", 0, handed_over=4, release_pose_error_max_m=0.1, drift_5s_m=2.0, drift_5s_n=3,
            **HANDOVER),
        row("B", "p", "reactive", 0, handed_over=2, release_pose_error_max_m=0.3, drift_5s_m=6.0, drift_5s_n=1,
            **HANDOVER),
        row("C", "p", "reactive", 0, handed_over=0, release_pose_error_max_m=0.0, drift_5s_m=float("nan"),
            drift_5s_n=0, **HANDOVER),
    ])
    t = summary_table(rows).iloc[0]
    assert t["handed_over"] == 6 and t["kept_replayed"] == 3 and t["left_net"] == 3 and t["emergency_brakes"] == 3
    assert t["release_pose_error_max_m"] == pytest.approx(0.3)
    assert t["drift_5s_m"] == pytest.approx((2.0 * 3 + 6.0) / 4)


def test_results_without_handover_figures_show_none():
    t = summary_table(pd.DataFrame(ROWS))
    assert t["release_pose_error_max_m"].isna().all() and t["drift_5s_m"].isna().all()
