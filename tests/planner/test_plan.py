import numpy as np
import pytest

from planner.plan import Plan


def test_a_plan_hands_over_its_executed_motion_else_the_chosen_candidate():
    candidates = np.zeros((2, 3, 4))
    candidates[1, :, 0] = [1.0, 2.0, 3.0]
    plan = Plan.from_scores(candidates, np.array([0.0, 1.0]), np.ones(2))
    np.testing.assert_array_equal(plan.trajectory, candidates[1])
    executed = np.ones((3, 4))
    np.testing.assert_array_equal(Plan.from_scores(candidates, np.array([0.0, 1.0]), np.ones(2), executed=executed).trajectory,
                                  executed)
    with pytest.raises(ValueError, match="executed"):
        Plan(candidates, np.zeros(2), np.ones(2), np.full(2, 0.5), 0, executed=np.ones((2, 4)))
