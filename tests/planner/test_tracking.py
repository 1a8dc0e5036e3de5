import numpy as np
import pytest

from planner.kinematics import rollout_np
from planner.tracking import TRACK_LOOKAHEAD_S, default_lookahead_s, tracked_trajectory

DT = 0.1


def plan_of(accel, yaw_rate=0.0, start=(0.0, 0.0, 0.0, 0.0)):
    accel = np.array(np.broadcast_to(np.asarray(accel, dtype=float), (30,)))
    return rollout_np(np.array(start), accel, np.full(30, yaw_rate), DT, smoothing_tau_s=0.0)


def test_a_departure_that_ramps_up_from_rest_is_brought_forward():
    # A human-like start: the acceleration ramps from 0 to 1.5 m/s^2 over 3 s.
    plan = plan_of(0.5 * DT * np.arange(1, 31))
    tracked = tracked_trajectory(plan, np.zeros(4), DT, lookahead_s=1.0)
    # The plan's first step moves 0.25 mm; the tracker accelerates at once towards the plan's
    # speed 1 s ahead (0.28 m/s, reached 1 s from now: 0.28 m/s^2).
    assert plan[0, 3] == pytest.approx(0.005)
    assert tracked[0, 3] == pytest.approx(plan[9, 3] / 1.0 * DT, rel=1e-6)
    # Replanned every step, each new plan starts from the tracked state, so that lead adds up.
    assert tracked[0, 3] > 5 * plan[0, 3] and tracked[-1, 0] > plan[-1, 0]


def test_steady_driving_and_braking_are_executed_as_planned():
    now = np.array([0.0, 0.0, 0.0, 8.0])
    steady = plan_of(0.0, start=now)
    np.testing.assert_allclose(tracked_trajectory(steady, now, DT), steady, atol=1e-9)
    # A plan that brakes from its first step is braked as hard as it asks, neither harder (the
    # lookahead's mean would be) nor softer.
    braking = plan_of(-3.0, start=now)
    tracked = tracked_trajectory(braking, now, DT)
    np.testing.assert_allclose(tracked[:, 3], braking[:, 3], atol=1e-9)


def test_the_tracker_follows_the_plans_heading():
    now = np.array([5.0, 2.0, 0.4, 6.0])
    turning = plan_of(0.0, yaw_rate=0.3, start=now)
    tracked = tracked_trajectory(turning, now, DT)
    np.testing.assert_allclose(tracked[:, 2], turning[:, 2], atol=1e-9)
    np.testing.assert_allclose(tracked[:, :2], turning[:, :2], atol=1e-6)


def test_no_lookahead_hands_over_the_plan_and_first_cuts_the_states():
    plan = plan_of(0.5 * DT * np.arange(1, 31))
    np.testing.assert_array_equal(tracked_trajectory(plan, np.zeros(4), DT, lookahead_s=0.0), plan)
    full = tracked_trajectory(plan, np.zeros(4), DT)
    np.testing.assert_array_equal(tracked_trajectory(plan, np.zeros(4), DT, first=1), full[:1])


def test_the_default_lookahead_is_off_for_a_model_with_the_control_low_pass():
    assert default_lookahead_s(0.0) == TRACK_LOOKAHEAD_S > 0
    assert default_lookahead_s(0.1) == 0.0


def test_a_requested_lookahead_overrides_the_default_and_must_not_be_negative():
    assert default_lookahead_s(0.1, 0.5) == 0.5
    assert default_lookahead_s(0.0, 0.0) == 0.0
    with pytest.raises(ValueError, match="at least 0"):
        default_lookahead_s(0.0, -1.0)
