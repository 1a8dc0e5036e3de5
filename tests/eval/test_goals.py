"""The paper's goals, on summary tables written by hand."""

import pandas as pd

from eval.goals import family_goals, goals_markdown, improves, meets_replay_goal


def summary(rows: list[tuple[str, str, float, float, float, float]], family: str = "ind") -> pd.DataFrame:
    """(planner, traffic, success %, collision %, outside road %, risk) -> a summary_table-like frame."""
    return pd.DataFrame([{"family": family, "planner": p, "traffic": t, "success_pct_mean": s,
                          "collision_pct_mean": c, "outside_road_pct_mean": o, "risk_factor_mean": r}
                         for p, t, s, c, o, r in rows])


def deltas(success, collision, base_collision, offroad, base_offroad, risk, base_risk):
    return {"success": success, "collision": collision, "baseline_collision": base_collision, "offroad": offroad,
            "baseline_offroad": base_offroad, "risk": risk, "baseline_risk": base_risk}


def test_the_replay_goal_needs_all_four_conditions():
    assert meets_replay_goal(deltas(5.0, 8.0, 10.0, 0.0, 3.0, 0.1, 0.2))
    assert not meets_replay_goal(deltas(4.9, 8.0, 10.0, 0.0, 3.0, 0.1, 0.2))  # success +4.9 only
    assert not meets_replay_goal(deltas(5.0, 8.1, 10.0, 0.0, 3.0, 0.1, 0.2))  # 0.81x collisions
    assert not meets_replay_goal(deltas(5.0, 8.0, 10.0, 0.1, 3.0, 0.1, 0.2))  # off the road
    assert not meets_replay_goal(deltas(5.0, 8.0, 10.0, 0.0, 3.0, 0.2, 0.2))  # risk not lower
    assert improves(deltas(0.1, 10.0, 10.0, 3.0, 3.0, 0.19, 0.2))
    assert not improves(deltas(0.0, 10.0, 10.0, 3.0, 3.0, 0.19, 0.2))


def test_family_goals_pick_the_variant_that_meets_the_replay_goal_and_check_it_under_reactive():
    table = summary([
        ("baseline", "replay", 50.0, 20.0, 10.0, 0.30), ("baseline", "reactive", 55.0, 10.0, 10.0, 0.20),
        ("collision", "replay", 60.0, 10.0, 5.0, 0.20), ("collision", "reactive", 54.0, 5.0, 5.0, 0.10),
        ("collision+offroad", "replay", 56.0, 16.0, 0.0, 0.25),
        ("collision+offroad", "reactive", 60.0, 5.0, 0.0, 0.10),
        ("pdm", "replay", 57.0, 0.0, 0.0, 0.05), ("pdm", "reactive", 70.0, 0.0, 0.0, 0.05),
    ])
    goals = family_goals(table, "ind", ["collision", "collision+offroad"])
    replay, reactive, best_replay, best_reactive = goals
    # collision is off the road 5%; collision+offroad: +6 pts, 16 <= 0.8 x 20, 0% off road, lower risk.
    assert replay.met and "collision+offroad: success +6.0 pts" in replay.figures
    assert reactive.met and "collision+offroad" in reactive.goal
    assert best_replay.met and best_replay.figures == "collision 60.0% vs pdm 57.0%"
    assert not best_reactive.met and best_reactive.figures == "collision+offroad 60.0% vs pdm 70.0%"
    text = goals_markdown(goals)
    assert text.count("\n") == len(goals) + 1 and "| **no** |" in text


def test_without_a_variant_meeting_it_the_replay_goal_fails_and_the_best_variant_is_checked():
    table = summary([
        ("baseline", "replay", 50.0, 20.0, 10.0, 0.30), ("baseline", "reactive", 50.0, 20.0, 10.0, 0.30),
        ("collision", "replay", 52.0, 10.0, 0.0, 0.20), ("collision", "reactive", 49.0, 10.0, 0.0, 0.20),
    ])
    replay, reactive = family_goals(table, "ind", ["collision"])
    assert not replay.met and not reactive.met  # +2 pts only; and worse success under reactive
    assert "collision: success -1.0 pts" in reactive.figures
