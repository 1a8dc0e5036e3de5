import math
from dataclasses import replace

import numpy as np
import pytest

from eval.diagnose import _path_errors, _reachable, diagnosis_table, stopped_car_figures, verdicts
from planner.kinematics import DEFAULT_LIMITS
from planner.plan import Plan


def test_reachable_targets_lie_between_full_braking_and_full_acceleration():
    # 10 m/s over 3 s: braking at 6 m/s^2 stops after 8.3 m; full throttle covers 43.5 m.
    got = _reachable(np.array([5.0, 10.0, 43.0, 50.0]), 10.0, 3.0, DEFAULT_LIMITS)
    assert got.tolist() == [False, True, True, False]


def test_path_errors_are_heading_and_lateral_offset_from_the_nearest_logged_point():
    path = np.stack([np.arange(10.0), np.zeros(10), np.zeros(10), np.ones(10)], axis=1)
    heading, lateral = _path_errors(np.array([5.2, -0.5, 0.1, 1.0]), path)
    assert heading == pytest.approx(math.degrees(0.1)) and lateral == pytest.approx(-0.5)  # right of the path: negative
    heading, lateral = _path_errors(np.array([5.2, 0.5, -0.1, 1.0]), path)
    assert heading == pytest.approx(-math.degrees(0.1)) and lateral == pytest.approx(0.5)


class Straight:
    """Plans at constant speed along +x, or stops within 2 m when ``stops``."""

    def __init__(self, stops: bool):
        self.stops = stops

    def plan(self, scene):
        x, y, _, v = scene.ego_now
        t = 0.1 * np.arange(1, 31)
        dx = np.minimum(v * t, 2.0) if self.stops else v * t
        return Plan.single(np.stack([x + dx, np.full(30, y), np.zeros(30), np.full(30, v)], axis=1))


def test_the_stopped_car_figure_tells_a_plan_that_stops_from_one_that_drives_through():
    assert stopped_car_figures(Straight(stops=True))["stopped_car_stops"] == 1.0
    through = stopped_car_figures(Straight(stops=False))
    assert through["stopped_car_stops"] == 0.0 and through["stopped_car_min_gap_m"] < 0


def test_verdicts_and_table_name_each_bound():
    good = {"first_yaw_rate_bias_radps": -0.01, "recovery_heading_deg": 1.5, "recovery_offset_m": 0.2,
            "recovery_residual_heading_deg": 1.0, "recovery_residual_offset_m": 0.1,
            "departure_rate": 0.9, "endpoint_gap_m": 0.8, "stopped_car_stops": 1.0}
    bad = {**good, "recovery_offset_m": 0.4, "stopped_car_stops": 0.5}
    assert all(verdicts(good).values())
    assert [k for k, ok in verdicts(bad).items() if not ok] == ["recovery offset <= 0.3 m", "stops before the stopped car"]
    table = diagnosis_table({"a": good, "b": bad}).splitlines()
    assert table[0] == "| figure | a | b |" and "| recovery offset <= 0.3 m | yes | **no** |" in table
    assert "| \\|first yaw-rate bias\\| <= 0.02 rad/s | yes | yes |" in table  # escaped: one cell, not three


@pytest.mark.sumo
def test_every_logged_figure_is_measured_on_the_tiny_recording(tmp_path, tiny_recording):
    import torch

    from eval.diagnose import logged_figures
    from planner.checkpoint import planner_payload, save_checkpoint
    from planner.dataset import DataConfig
    from planner.learned import LearnedPlanner
    from planner.model import ConstraintPlanner, ModelConfig

    torch.manual_seed(0)
    path = save_checkpoint(tmp_path / "c.pt", planner_payload(ConstraintPlanner(ModelConfig()), "collision", DataConfig()))
    planner = LearnedPlanner(path)
    sparse = replace(planner.data_config, sample_every_s=2.0)  # a few scenes: each fast one drives 5 x 3 s
    figures = logged_figures(planner, [(tiny_recording, sc) for sc in tiny_recording.scenarios[:3]], sparse)
    assert figures["straight_scenes"] > 0
    assert figures["recovery_plans"] <= 4 * figures["straight_scenes"]  # four perturbations of the fast ones
    for key in ("recovery_floor_offset_m", "recovery_residual_offset_m", "closed_loop_recovery_residual_offset_m",
                "recovery_teacher_heading_deg", "recovery_teacher_offset_m"):
        assert figures[key] >= 0.0, key
    assert abs(figures["closed_loop_recovery_floor_signed_offset_m"]) <= figures["closed_loop_recovery_floor_offset_m"]
    assert 0.0 <= figures["reward_top_is_nearest"] <= 1.0 and figures["endpoint_gap_m"] >= 0.0
    assert 0.0 <= figures["constraint_auroc_logged"] <= 1.0
    quick = logged_figures(planner, [(tiny_recording, sc) for sc in tiny_recording.scenarios[:3]], sparse, recovery=False)
    assert quick["recovery_plans"] == 0 and math.isnan(quick["recovery_offset_m"])
    assert math.isnan(quick["recovery_teacher_heading_deg"])
    assert quick["turn_scenes"] == 0 and math.isnan(quick["turn_driven_share"])
    assert math.isnan(quick["closed_loop_departure_rate"])
    assert math.isnan(figures["closed_loop_departure_rate"]) == (figures["departure_scenes"] == 0)
    assert math.isnan(figures["turn_driven_share"]) == (figures["turn_scenes"] == 0)
    assert quick["first_yaw_rate_bias_radps"] == figures["first_yaw_rate_bias_radps"]
    assert math.isfinite(figures["teacher_first_yaw_rate_bias_radps"])
    gain = figures["first_yaw_rate_gain"]
    assert math.isfinite(gain) and figures["first_yaw_rate_fixed_point_radps"] == pytest.approx(
        figures["first_yaw_rate_bias_radps"] / (1 - gain))


@pytest.mark.sumo
def test_closed_loop_figures_come_from_replay_episodes_of_the_checkpoint(tmp_path, tiny_recording, tiny_cache):
    import torch

    from eval.diagnose import closed_loop_auroc
    from planner.checkpoint import planner_payload, save_checkpoint
    from planner.dataset import DataConfig
    from planner.model import ConstraintPlanner, ModelConfig

    torch.manual_seed(0)
    path = save_checkpoint(tmp_path / "c.pt", planner_payload(ConstraintPlanner(ModelConfig()), "collision", DataConfig()))
    figures = closed_loop_auroc(path, tiny_recording.scenarios[0].id, str(tiny_cache))
    assert figures["closed_loop_episodes"] == 1.0
    assert 0.0 <= figures["closed_loop_chosen_bad_share"] <= 1.0
    share = figures["closed_loop_safe_alternative_share"]
    assert math.isnan(share) or 0.0 <= share <= 1.0


@pytest.mark.sumo
def test_driving_from_a_perturbed_start_moves_along_the_first_step_of_each_plan(tiny_recording):
    from eval.diagnose import _drive
    from planner.dataset import DataConfig, logged_steps
    from planner.recovery import perturb_history

    sc = tiny_recording.scenarios[0]
    ls = next(s for s in logged_steps(tiny_recording, sc, DataConfig()) if s.tracks.states[s.ego, s.step, 3] > 3.0)
    seen = []

    class Hold:
        """Plans to keep the heading and speed it is given."""

        def plan(self, scene):
            seen.append(scene.ego_now.copy())
            x, y, h, v = scene.ego_now
            d = v * 0.1 * np.arange(1, 31)
            return Plan.single(np.stack([x + d * np.cos(h), y + d * np.sin(h), np.full(30, h), np.full(30, v)], axis=1))

    start = perturb_history(ls.history.states[ls.ego], 0.0, math.radians(10.0))
    driven = _drive(Hold(), ls, start, sc, tiny_recording)
    end = driven[-1]
    assert len(seen) == ls.horizon_steps == len(driven)
    np.testing.assert_allclose(seen[0], start[-1])
    x, y, h, v = start[-1]
    # Each plan is driven for one step and the next plan starts there: 3 s along the 10-degree heading.
    np.testing.assert_allclose(end, [x + 3.0 * v * np.cos(h), y + 3.0 * v * np.sin(h), h, v], atol=1e-9)
