"""Feasibility and comfort on hand-built motions: constant speed, a hard brake, a jump, a spin on the
spot, a sharp turn, a bang-bang plan; each bound's answer follows from arithmetic."""

import numpy as np
import pytest

from bridge.kinematic_metrics import (
    DEFAULT_FEASIBILITY,
    FeasibilityBounds,
    comfort,
    feasibility,
    savgol_derivative,
    step_motion,
)

DT = 0.1


def drive(speeds, yaw_rates=None, x0=0.0, heading0=0.0):
    """States (S, 4) of a car driving the given speed per step (and yaw rate), from (x0, 0)."""
    speeds = np.asarray(speeds, dtype=float)
    yaw = np.zeros(len(speeds)) if yaw_rates is None else np.asarray(yaw_rates, dtype=float)
    heading = heading0 + np.concatenate([[0.0], np.cumsum(yaw[:-1] * DT)])
    step = np.concatenate([[0.0], speeds[:-1] * DT])
    x = x0 + np.cumsum(step * np.cos(heading))
    y = np.cumsum(step * np.sin(heading))
    return np.column_stack([x, y, heading, speeds])


def test_constant_speed_is_feasible_and_comfortable():
    states = drive(np.full(60, 12.0))
    f = feasibility(states, DT)
    assert not f["infeasible"] and f["infeasible_steps"] == 0
    assert f["max_accel_mps2"] == pytest.approx(0.0, abs=1e-9)
    assert comfort(states, DT) == {"comfortable": True, "comfort_exceeded": ""}


def test_speed_acceleration_and_jerk_come_from_positions_not_from_the_claimed_speed():
    states = drive([10.0, 10.0, 11.0, 13.0, 13.0])
    states[:, 3] = 0.0  # what the plan claims does not matter
    m = step_motion(states, DT)
    np.testing.assert_allclose(m.speed_mps, [10.0, 10.0, 11.0, 13.0])
    np.testing.assert_allclose(m.accel_mps2, [0.0, 10.0, 20.0])
    np.testing.assert_allclose(m.jerk_mps3, [100.0, 100.0])


def test_a_jump_of_a_hundred_metres_in_one_step_is_infeasible():
    states = drive(np.full(30, 10.0))
    states[15:, 0] += 111.0  # teleported at step 15
    f = feasibility(states, DT)
    assert f["infeasible"] and f["max_accel_mps2"] > 10_000


def test_a_sideways_jump_is_infeasible_too():
    states = drive(np.full(30, 10.0))
    states[15:, 1] += 3.2  # a lane's width in 0.1 s
    assert feasibility(states, DT)["infeasible"]


def test_braking_within_the_bound_is_feasible_beyond_it_not_but_uncomfortable_either_way():
    at = drive(np.maximum(20.0 - 9.0 * DT * np.arange(30), 0.0))  # 9 m/s^2, within 10.4, and stops
    beyond = drive(np.maximum(20.0 - 11.0 * DT * np.arange(30), 0.0))
    assert not feasibility(at, DT)["infeasible"]
    assert feasibility(beyond, DT)["infeasible"]
    c = comfort(at, DT)
    assert not c["comfortable"] and "lon_accel" in c["comfort_exceeded"]


def test_jerk_beyond_a_full_brake_built_up_in_a_tenth_of_a_second_is_infeasible():
    bang = 10.0 + np.tile([0.0, 0.55, 0.0, -0.55], 10)  # +-5.5 m/s^2 every step: jerk 110 m/s^3
    f = feasibility(drive(bang), DT)
    assert f["infeasible"] and f["max_jerk_mps3"] == pytest.approx(110.0)
    assert f["max_accel_mps2"] == pytest.approx(5.5)
    assert not feasibility(drive(10.0 + np.tile([0.0, 0.45, 0.0, -0.45], 10)), DT)["infeasible"]  # 90


def test_turning_on_the_spot_and_tighter_than_the_curvature_bound_are_infeasible():
    spin = drive(np.zeros(20), yaw_rates=np.full(20, 0.5))  # standing, turning at 0.5 rad/s
    assert feasibility(spin, DT)["infeasible"]
    tight = drive(np.full(20, 2.0), yaw_rates=np.full(20, 0.8))  # radius 2.5 m < 3.3 m
    assert feasibility(tight, DT)["infeasible"]
    turn = drive(np.full(20, 2.0), yaw_rates=np.full(20, 0.5))  # radius 4 m
    f = feasibility(turn, DT)
    assert not f["infeasible"] and f["max_curvature_1pm"] == pytest.approx(0.25)


def test_the_yaw_rate_bound_holds_at_speed():
    assert DEFAULT_FEASIBILITY.max_yaw_rate_radps == pytest.approx(np.sqrt(0.3 * 10.4))
    fast = drive(np.full(20, 20.0), yaw_rates=np.full(20, 2.0))  # curvature 0.1, but 40 m/s^2 sideways
    assert feasibility(fast, DT)["infeasible"]
    assert not feasibility(fast, DT, FeasibilityBounds(max_yaw_rate_radps=2.5))["infeasible"]


def test_a_fast_curve_is_uncomfortable_sideways():
    curve = drive(np.full(40, 15.0), yaw_rates=np.full(40, 0.4))  # 6 m/s^2 sideways, yaw rate 0.4
    c = comfort(curve, DT)
    assert c["comfort_exceeded"] == "lat_accel"


def test_the_filter_differentiates_a_quadratic_exactly():
    t = DT * np.arange(15)
    np.testing.assert_allclose(savgol_derivative(2.0 * t**2 - t, DT), 4.0 * t - 1.0, atol=1e-9)
    np.testing.assert_allclose(savgol_derivative(np.array([0.0, 1.0, 2.0]), DT), [10.0, 10.0, 10.0])


def test_a_plan_that_starts_at_another_speed_than_the_cars_is_a_jump():
    plan = drive(np.full(20, 30.0))
    plan[0, 3] = 33.4  # the car drove at 33.4 m/s when the planner took over; its plan is at 30 at once
    f = feasibility(plan, DT)
    assert f["infeasible"] and f["max_accel_mps2"] == pytest.approx(34.0)
    plan[0, 3] = 30.5
    assert not feasibility(plan, DT)["infeasible"]  # 5 m/s^2
